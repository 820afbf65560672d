"""Domains for infocontrol: environments to rank action sets on (the library knows none of them)."""
