"""Wind as air velocity: a mean plus seeded Dryden-type gusts (world frame, m/s).

The air moves; the vehicle feels it only through its drag, which depends on
its velocity relative to the air (:mod:`~leafnbv.sim.quadrotor`).  Gusts
follow the first-order (longitudinal) Dryden form on every axis: each
component is a Gauss-Markov process with standard deviation ``gust_sigma``
and correlation time ``L / V``, where ``L`` is the turbulence length scale
and ``V`` the mean wind speed (floored at ``min_speed`` so that a calm mean
does not freeze the gusts).  The process is discretised exactly, so its
statistics do not depend on the step.  MIL-F-8785C gives the form; the
length scale near the ground is of the order of the height, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WindParams:
    """Mean wind and gusts (world ENU, m/s)."""

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Mean air velocity, m/s."""
    gust_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Standard deviation of each gust component, m/s (0 = steady)."""
    length_scale: float = 1.0
    """Dryden turbulence length scale L, metres."""
    min_speed: float = 0.5
    """Floor on the speed V in the correlation time L / V, m/s."""

    def __post_init__(self):
        if self.length_scale <= 0 or self.min_speed <= 0:
            raise ValueError(f"wind length_scale and min_speed must be positive, got {self}")
        if any(s < 0 for s in self.gust_sigma):
            raise ValueError(f"wind gust_sigma must not be negative, got {self.gust_sigma}")

    @property
    def calm(self) -> bool:
        return not any(self.mean) and not any(self.gust_sigma)

    @property
    def correlation_time(self) -> float:
        """Seconds: L / V."""
        return self.length_scale / max(float(np.linalg.norm(self.mean)), self.min_speed)


class Wind:
    """The air velocity at each step; one seeded generator, one gust state."""

    def __init__(self, params: WindParams = WindParams(), rng: np.random.Generator | None = None):
        self.p = params
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.sigma = np.asarray(params.gust_sigma, float)
        self.mean = np.asarray(params.mean, float)
        # start in the stationary distribution, so gusts are there from the first step
        self.gust = self.sigma * self.rng.normal(size=3) if self.sigma.any() else np.zeros(3)

    def step(self, dt: float) -> np.ndarray:
        """(3,) m/s world air velocity after advancing the gusts by ``dt`` s."""
        if self.sigma.any():
            phi = np.exp(-dt / self.p.correlation_time)
            self.gust = phi * self.gust + self.sigma * np.sqrt(1.0 - phi * phi) * self.rng.normal(size=3)
        return self.mean + self.gust
