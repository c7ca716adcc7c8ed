"""A user's package of rotorlab blocks (used by rotorlab's tests)."""
