"""``envs.fast``: the name of the compiled backend kept from the last round; it lives in
``envs.collision.fast`` now."""

from envs.collision.fast import FastChecker

__all__ = ["FastChecker"]
