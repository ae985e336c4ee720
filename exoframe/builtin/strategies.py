"""The built-in feedback strategies (C0-C3) by entry-point name, made without the registry.

Experiments and benchmarks that compare the four strategies side by side build them here, so they run the
same plugin classes a session loads, with the same config validation, and need no installed metadata.
"""

from __future__ import annotations

import importlib

from exoframe.kinds.feedback import FeedbackContext

#: entry-point name -> (module, class) of the built-in strategies
STRATEGIES = {
    "none": ("exoframe.builtin.feedback_none", "NoFeedback"),
    "force-reflection": ("exoframe.builtin.feedback_reflection", "ForceReflection"),
    "virtual-compliance": ("exoframe.builtin.feedback_compliance", "VirtualComplianceFeedback"),
    "force-blend": ("exoframe.builtin.feedback_blend", "ForceBlend"),
}


def make_strategy(name: str, dt_s: float = 1e-3, profile: object = None, config: dict | None = None):
    """Instantiate a built-in strategy by entry-point name (without the registry), validating ``config``.

    Args:
        name: one of :data:`STRATEGIES` (``none``, ``force-reflection``, ``virtual-compliance``,
            ``force-blend``).
        dt_s: the tick period, s.
        profile: the operator's profile, passed on in the strategy's context (None: none).
        config: the strategy's config table (validated by its pydantic ``Config``).

    Raises:
        ValueError: ``name`` is not a built-in strategy.
    """
    if name not in STRATEGIES:
        raise ValueError(f"unknown built-in feedback strategy {name!r}; allowed: {', '.join(STRATEGIES)}")
    mod, cls_name = STRATEGIES[name]
    cls = getattr(importlib.import_module(mod), cls_name)
    return cls(cls.Config.model_validate(config or {}), FeedbackContext(dt_s=dt_s, profile=profile))
