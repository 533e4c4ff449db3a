"""The merge task, without PettingZoo: options and their termination, the rewards as named terms
and the paper's metrics, the roles (merger and blocker, defined once), the scripted skills and
the rule policy, domain randomisation."""
