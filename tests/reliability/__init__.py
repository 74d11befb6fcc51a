"""Reliability: bad input and crashes (issue 18) give one clear error, never a hang or a traceback."""
