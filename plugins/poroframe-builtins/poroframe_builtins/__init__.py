"""poroframe's built-in plugins: each top-level module is one entry point of the ``poroframe`` group,
and ``laws`` holds the built-in laws, one per module, with the contracts of their slots."""
