"""Using an identified model for control: tracking a path it was not trained on, beside the PID alone and the true
model."""
from gfid_moo.control.tracking import (CONTROL_RATE_HZ, PATH_KINDS, ControlError, Tracking, TrackingTask, check_model,
                                       check_model_robot, compare_controllers, model_feedforward, tracking_path,
                                       true_feedforward)

__all__ = ["CONTROL_RATE_HZ", "PATH_KINDS", "ControlError", "Tracking", "TrackingTask", "check_model",
           "check_model_robot", "compare_controllers", "model_feedforward", "tracking_path", "true_feedforward"]
