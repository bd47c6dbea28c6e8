"""Packaged data: fitted model parameters and the default step database."""
