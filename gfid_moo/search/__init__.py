"""Running an algorithm on a GreyBoxFuzzyProblem, checkpoints, and choosing the model (the top of the stack)."""
