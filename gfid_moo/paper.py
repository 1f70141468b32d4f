"""The paper's published values (Nemes & Lantos): Table 1's constants, Tables 2 and 3, the test error bound."""
from __future__ import annotations

import pandas as pd

# Table 1: the least-squares constants of the paper's 15 SCARA unknowns.
PAPER_TABLE_1 = {
    "D11": 5.0241, "D12": 0.84815, "D14": 0.004001, "D22": 1.1445, "D24": 0.004039, "D33": 130.2521,
    "D44": 0.409, "D112": 0.023372, "D114": -0.002136, "D214": -0.004013, "D3": 67.1985,
    "f1": 14.5031, "f2": 13.7999, "f3": 3948.9, "f4": 13.4002,
}

# The paper's Table 2 (number of MFs per input of the three FLSs) and its test error bound.
PAPER_TABLE_2 = pd.DataFrame({"D11": [0, 2, 0, 1], "D12": [0, 2, 0, 1], "D112": [0, 1, 0, 1]},
                             index=[f"# MFs for q{j}" for j in range(1, 5)])
PAPER_TEST_ERROR_PERCENT = 0.5  # "the maximal error of the model is less than 0.5%"
# The paper's Table 3 as printed: per MF (centre, spread; MFs numbered over the inputs q2, q4),
# per rule (consequents bias, q2, q4; weight).
PAPER_TABLE_3 = pd.DataFrame(
    {"D11": ["0.72582, -0.108", "1.5936, 1.5899", "0.60622, -0.23437",
             "4.6717, -3.7732, 1.2926; 1.0", "-4.2234, -7.2138, 1.401; 1.0"],
     "D12": ["2.2645, -1.4503", "3.0183, -0.3475", "0.79941, 2.242",
             "1.9401, 1.4625, -3.2653; 1.0", "-3.6023, -1.694, 5.7801; 0.61765"],
     "D112": ["0.0036922, 1.3798", "", "2.3046, -1.5499", "4.2849, -3.5749, -7.7998; 0.30392", ""]},
    index=["MF1 (q2)", "MF2 (q2)", "MF3 (q4)", "Rule1", "Rule2"])
