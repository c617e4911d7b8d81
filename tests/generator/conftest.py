"""Room specs sampled once per test session (sampling a furnished room takes seconds)."""

from __future__ import annotations

from pathlib import Path

import pytest

from generator.definition import definition_from_dict, load_definition, scene_ids
from generator.sampling import make_scene_spec

REPO = Path(__file__).resolve().parents[2]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
DEFAULT = load_definition(REPO / "manifests" / "default.toml")
# crowded: the most objects a room takes, rooms of the two types with the most furniture, longer paths
CROWDED = definition_from_dict(
    {**DEFAULT.to_dict(), "name": "crowded", "seed": 99, "rooms": {**DEFAULT.to_dict()["rooms"], "count": 2,
                                                                    "frames": 20, "objects": [16, 40]}}
)
DEFINITIONS = {"tiny": TINY, "default": DEFAULT, "crowded": CROWDED}


@pytest.fixture(scope="session")
def room_specs() -> dict[str, list]:
    """{"tiny": [...], "default": [...], "crowded": [...]} RoomSceneSpecs of those definitions."""
    return {
        name: [make_scene_spec(d, f, i) for f, i, _ in scene_ids(d) if f == "room"] for name, d in DEFINITIONS.items()
    }


@pytest.fixture(scope="session")
def all_rooms(room_specs) -> list[tuple[str, object]]:
    """[(definition name, spec)] of every sampled room."""
    return [(name, s) for name, specs in room_specs.items() for s in specs]


@pytest.fixture(scope="session")
def definitions() -> dict:
    """{"tiny", "default", "crowded"} -> DatasetDefinition."""
    return DEFINITIONS
