"""LeRobot plug-in: importing it registers ``--policy.type=de_executor`` and ``de_monolithic``
(see ``de_distill.distill``) and prints de-distill's input errors as one line."""

from de_distill.distill import register_policy_types
from de_distill.plugin_errors import install_one_line_errors

register_policy_types()
install_one_line_errors()
