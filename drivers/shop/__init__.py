"""The shop PC: the persistent job queue and the worker that runs it."""
