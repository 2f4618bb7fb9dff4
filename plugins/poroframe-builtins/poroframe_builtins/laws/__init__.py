"""The built-in laws, one per module, and the contracts of the built-in phases' law slots (``contracts``)."""
