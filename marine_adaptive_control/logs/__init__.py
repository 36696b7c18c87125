"""Logs: MCAP reading and writing (:mod:`.mcap_io`), offline run logs, log reports, stored estimates."""
