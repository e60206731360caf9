"""CAN input: DBC + YAML signal map → samples, from a live python-can bus (``live``) or log files
(``logs``, ``offline``); shipped profiles in ``profiles/``. The node only listens, never transmits."""
