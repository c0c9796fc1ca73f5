"""Navigation measurement noise: seeded Gaussian errors on ``eta`` and ``nu``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ConfigError


@dataclass
class MeasurementNoise:
    """Independent zero-mean Gaussian noise; standard deviations in m, rad, m/s and rad/s."""

    position_std: float = 0.0
    heading_std: float = 0.0
    velocity_std: float = 0.0
    yaw_rate_std: float = 0.0
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        for name in ("position_std", "heading_std", "velocity_std", "yaw_rate_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"must be finite and >= 0, got {value}", key=name)
        self._rng = np.random.default_rng(self.seed)
        self._std = np.array(
            [
                self.position_std,
                self.position_std,
                self.heading_std,
                self.velocity_std,
                self.velocity_std,
                self.yaw_rate_std,
            ]
        )

    @property
    def enabled(self) -> bool:
        return bool(np.any(self._std > 0.0))

    def apply(self, eta, nu):
        """Return noisy copies ``(eta, nu)`` as tuples; heading wrapped to (-pi, pi]."""
        x = np.concatenate([eta, nu]) + self._rng.standard_normal(6) * self._std
        psi = math.remainder(float(x[2]), 2.0 * math.pi)
        return (float(x[0]), float(x[1]), psi), (float(x[3]), float(x[4]), float(x[5]))
