"""A recording read back with the SDK (``rerun.chunk.RrdReader``): entities, timelines, components, blueprint.

For tests and checks: :func:`read_recording` gives, per entity, its rows,
timelines and component columns, and the blueprint's views with their
origin, contents query and per-entity overrides.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class EntityInfo:
    """One entity of a recording: rows, the timelines of its temporal rows, component columns, any static row."""

    rows: int = 0
    timelines: set = field(default_factory=set)
    components: set = field(default_factory=set)
    static: bool = False


@dataclass
class BlueprintView:
    """A view of the blueprint: class (``3D``, ``2D``, ``TimeSeries``, ...), name, origin, contents query,
    ``overrides`` ({entity path: {component: value}}) and ``properties`` ({archetype: {component: value}})."""

    view_class: str
    name: str
    origin: str
    contents: list
    overrides: dict = field(default_factory=dict)
    properties: dict = field(default_factory=dict)


@dataclass
class RecordingContents:
    """An .rrd read back."""

    entities: dict
    """{entity path: EntityInfo}"""
    views: list
    """The blueprint's :class:`BlueprintView` s (empty: no blueprint was sent)."""
    panels: dict
    """{panel (``time_panel``, ...): {component: value}}"""
    batches: dict = field(default_factory=dict, repr=False)
    """Per entity, its chunks as Arrow record batches."""

    def column(self, entity: str, component: str) -> list:
        """Every value of one component column of ``entity``, in file order (e.g. ``"Scalars:scalars"``)."""
        return [v for batch in self.batches.get(entity, []) if component in batch.schema.names
                for v in batch.column(component).to_pylist()]

    def times(self, entity: str, timeline: str) -> list:
        """The ``timeline`` values of ``entity``'s temporal rows, in file order."""
        return [t for batch in self.batches.get(entity, []) if timeline in batch.schema.names
                for t in batch.column(timeline).to_pylist()]

    def views_of(self, view_class: str) -> list:
        return [v for v in self.views if v.view_class == view_class]


def _components(batch) -> dict:
    """{component: its last value} of a record batch (one row per blueprint chunk)."""
    out = {}
    for name in batch.schema.names:
        if ":" in name:
            values = batch.column(name).to_pylist()
            v = values[-1] if values else None
            out[name] = v[0] if isinstance(v, list) and len(v) == 1 else v
    return out


def _as_list(v) -> list:
    return [] if v is None else [v] if isinstance(v, str) else list(v)


def read_recording(path) -> RecordingContents:
    """Read an .rrd: its first recording's entities, and its blueprint's views and panels."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    entities: dict[str, EntityInfo] = {}
    batches: dict[str, list] = {}
    for chunk in reader.stream().to_chunks():
        e = str(chunk.entity_path)
        info = entities.setdefault(e, EntityInfo())
        info.rows += int(chunk.num_rows)
        if chunk.is_static:
            info.static = True
        else:
            info.timelines |= set(chunk.timeline_names)
        batch = chunk.to_record_batch()
        info.components |= {n for n in batch.schema.names if ":" in n}
        batches.setdefault(e, []).append(batch)
    parts: dict[str, dict] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            parts.setdefault(str(chunk.entity_path), {}).update(_components(chunk.to_record_batch()))
    views = []
    for p, comp in parts.items():
        segs = p.strip("/").split("/")
        if len(segs) == 2 and segs[0] == "view":
            v = BlueprintView(comp.get("ViewBlueprint:class_identifier"), comp.get("ViewBlueprint:display_name"),
                              comp.get("ViewBlueprint:space_origin"),
                              _as_list(parts.get(f"{p}/ViewContents", {}).get("ViewContents:query")))
            for q, qc in parts.items():
                if q.startswith(f"{p}/ViewContents/overrides/") and q.endswith("/visualizers"):
                    ent = "/" + q[len(f"{p}/ViewContents/overrides/"):-len("/visualizers")]
                    v.overrides.setdefault(ent, {}).update(qc)
                elif q.startswith(f"{p}/") and q.count("/") == p.count("/") + 1 and not q.endswith("ViewContents"):
                    v.properties[q.rsplit("/", 1)[1]] = qc
            views.append(v)
    panels = {p.strip("/"): c for p, c in parts.items() if p.strip("/").endswith("_panel")}
    return RecordingContents(entities, views, panels, batches)
