"""Wiring between the simulated camera (sim) and the planner's rendered visibility."""

from __future__ import annotations

from dataclasses import dataclass

from leafnbv.sim.camera import DepthFrame, Intrinsics, NoiseModel, render
from leafnbv.sim.world import SimWorld


@dataclass
class WorldRenderer:
    """Implements ``planner.visibility.Renderer`` by rendering a :class:`SimWorld` at a view's pose.

    ``key`` names the plant, the world's bodies (their meshes) and the camera, so
    cached visibility is never reused across scenes, meshings or intrinsics.
    """

    world: SimWorld
    intrinsics: Intrinsics
    plant_key: str
    noise: NoiseModel | None = None
    rng: object = None

    @property
    def key(self) -> str:
        bodies = self.world.plant.digest if self.world.plant is not None else "no-plant"
        return f"{self.plant_key} bodies={bodies} {self.intrinsics!r} noise={self.noise!r}"

    def render_view(self, view) -> DepthFrame:
        return render(self.world, view.cam_to_world(), self.intrinsics, self.noise, self.rng)
