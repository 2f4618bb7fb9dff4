"""poroframe's built-in plugins: each module is one entry point of the ``poroframe`` group."""
