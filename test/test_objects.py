"""The object declarations (svip.cell.objects, config/objects.yaml): the registry, its errors,
what the cell, setups and perception take from it, and the placements it must not change."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from svip.cell.objects import (
    BoxShape,
    CylinderShape,
    ObjectRegistry,
    load_object_registry,
    object_registry,
)
from svip.cell.setups import sample_setup
from svip.config import ConfigError, config_path
from svip.perception.labels import Label, LabelPatterns, label_names
from svip.perception.settings import load_perception_config

OBJECTS = object_registry()

# ACT's transfer cube, as the next task would declare it: data only.
CUBE = {
    "label": 9,
    "body": "box",
    "joint": "red_box_joint",
    "geoms": ["red_box"],
    "rest_z": 0.02,
    "shape": {"box": [0.02, 0.02, 0.02]},
    "graspable": True,
}


def declarations() -> dict:
    return yaml.safe_load(config_path("objects.yaml").read_text())


def write_objects(tmp_path: Path, raw: dict) -> Path:
    path = tmp_path / "objects.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def test_the_registry_reads_the_project_objects() -> None:
    cubes = tuple(f"cube_{k}" for k in range(2, 9))  # Table-to-Bin's (tasks.yaml clearance)
    assert OBJECTS.names == (
        *("peg", "socket", "pole", "bin", "cube", *cubes, "corner_bin"),
        *("wedge", "block"),  # the tilted setups' supports
    )
    # recorded bags in data/demos store these integers
    assert OBJECTS.labels() == {
        "peg": 5,
        "socket": 6,
        "pole": 7,
        "bin": 8,
        "cube": 9,
        **{c: 10 + k for k, c in enumerate(cubes)},
        "corner_bin": 17,
        "wedge": 18,
        "block": 19,
    }
    assert [OBJECTS.name_of(label) for label in range(5, 20)] == list(OBJECTS.names)
    peg = OBJECTS["peg"]
    assert (peg.body, peg.joint, peg.geoms, peg.rest_z) == (
        "peg",
        "red_peg_joint",
        ("red_peg",),
        0.01,
    )
    assert peg.shape == BoxShape((0.06, 0.01, 0.01)) and peg.footprint_half == (0.06, 0.01)
    assert OBJECTS["socket"].footprint_half == (0.06, 0.022)
    assert OBJECTS["socket"].part("pin") == ("pin",)
    assert OBJECTS["pole"].shape == CylinderShape(0.0175, 0.15)
    assert OBJECTS.graspable() == ("peg", "socket", "pole", "cube", *cubes)  # the bins are fixed
    assert OBJECTS.free() == ("peg", "socket", "pole", "cube", *cubes)


def test_the_yaw_symmetry_is_the_objects() -> None:
    # a box looks the same after a half turn, the cube after a quarter turn, an upright
    # cylinder at any turn; the cube says so itself, the others have their shape's default
    assert {n: OBJECTS[n].yaw_symmetry for n in OBJECTS.names} == {
        "peg": 2, "socket": 2, "pole": 0, "bin": 2, "cube": 4,
        **{f"cube_{k}": 4 for k in range(2, 9)}, "corner_bin": 2, "wedge": 2, "block": 2,
    }  # fmt: skip
    assert OBJECTS["cube"].yaw_period == pytest.approx(math.pi / 2)
    assert OBJECTS["peg"].yaw_period == pytest.approx(math.pi)
    assert OBJECTS["pole"].yaw_period is None
    # undeclared, a square box gets a box's default (the half turn): its declaration says 4
    assert ObjectRegistry.from_mapping({"cube": CUBE})["cube"].yaw_symmetry == 2


def test_label_patterns_default_to_the_geoms_and_body() -> None:
    assert (OBJECTS["peg"].geom_patterns, OBJECTS["peg"].body_patterns) == (("red_peg",), ("peg",))
    # declared explicitly where the geoms do not say it (what perception matched before)
    assert OBJECTS["socket"].geom_patterns == ("pin", "socket-*")


def test_label_names_are_the_cell_parts_and_the_objects() -> None:
    names = label_names(OBJECTS)
    assert names == {
        0: "background",
        1: "table",
        2: "robot",
        3: "gripper_left",
        4: "gripper_right",
        5: "peg",
        6: "socket",
        7: "pole",
        8: "bin",
        9: "cube",
        **{8 + k: f"cube_{k}" for k in range(2, 9)},
        17: "corner_bin",
        18: "wedge",
        19: "block",
    }


def test_a_new_object_is_found_with_its_label(tmp_path: Path) -> None:
    raw = declarations()
    raw["cube"] = CUBE
    objects = load_object_registry(str(write_objects(tmp_path, raw)))
    assert objects.label_of("cube") == 9 and objects.name_of(9) == "cube"
    assert objects["cube"].footprint_half == (0.02, 0.02)
    # perception takes it from the registry: measured, with its box as the model, and labelled
    config = load_perception_config(objects=objects)
    assert ("cube", 9) in config.cloud.objects and 9 in config.cloud.scene_labels
    assert config.cloud.model_of("cube") is not None
    assert config.labels.label_of("red_box", "box") == 9
    assert config.labels.label_of("table", "table") == Label.TABLE


def test_unknown_names_and_labels_list_the_known_ones() -> None:
    with pytest.raises(KeyError, match=r"unknown object 'cup'.*peg, socket, pole, bin"):
        OBJECTS.label_of("cup")
    with pytest.raises(KeyError, match="no object has label 3"):
        OBJECTS.name_of(3)
    with pytest.raises(KeyError, match="no part 'lid'"):
        OBJECTS["socket"].part("lid")


def test_a_duplicate_label_is_an_error(tmp_path: Path) -> None:
    raw = declarations()
    raw["cube"] = {**CUBE, "label": 5}
    with pytest.raises(ConfigError, match="'cube' and 'peg' both have label 5"):
        load_object_registry(str(write_objects(tmp_path, raw)))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"colour": "red"}, r"unknown keys \['colour'\]"),
        ({"body": None}, "missing key 'body'"),
        ({"label": 3}, "label 3 outside 5..255"),
        ({"label": "five"}, "label must be an integer"),
        ({"shape": {"sphere": 0.02}}, "unknown shape 'sphere'"),
        ({"shape": {"box": [0.02, 0.02]}}, "expected 3 numbers"),
        ({"graspable": "yes"}, "graspable must be true or false"),
        ({"parts": {"lid": ["red_lid"]}}, r"\['red_lid'\] are not among its geoms"),
        ({"added": {"position": [0, 0], "rgba": [1, 0, 0, 1], "colour": 1}}, "unknown keys"),
        ({"yaw_symmetry": -1}, "yaw_symmetry must be an integer n >= 1"),
        ({"yaw_symmetry": 1.5}, "yaw_symmetry must be an integer"),
        ({"yaw_symmetry": True}, "yaw_symmetry must be an integer"),
    ],
)
def test_bad_declarations_are_rejected(tmp_path: Path, change: dict, message: str) -> None:
    cube = {**CUBE, **change}
    cube = {k: v for k, v in cube.items() if v is not None}
    with pytest.raises(ConfigError, match=message):
        ObjectRegistry.from_mapping({"cube": cube})


def test_an_object_label_pattern_in_perception_yaml_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"declared in objects\.yaml"):
        LabelPatterns.from_mapping({"peg": {"geoms": ["red_peg"]}}, OBJECTS)


def test_the_cell_takes_the_reward_geoms_from_the_declarations() -> None:
    from svip.cell.cell_config import cell_config

    contacts = cell_config().contacts
    assert (contacts.peg, contacts.pin) == ("red_peg", "pin")
    assert contacts.socket == ("socket-1", "socket-2", "socket-3", "socket-4")


# (setup, seed, stream) -> object -> (x, y, yaw), as HEAD's samplers drew them before the
# objects were declared in objects.yaml (commit ec0b215): the placements must not move.
PINNED = {
    ("id", 0, "demonstrations"): {
        "peg": (0.16369616873214543, 0.45395734275277405, 0.0),
        "socket": (-0.19590264760638054, 0.40330552710570583, 0.0),
    },
    ("id", 7000, "evaluation"): {
        "peg": (0.10206106163005642, 0.4375807329813035, 0.0),
        "socket": (-0.13103017102903974, 0.4651522748604387, 0.0),
    },
    ("xy-ood", 7000, "evaluation"): {
        "peg": (0.15052508141114995, 0.42605969715277336, 0.0),
        "socket": (-0.2878028303503183, 0.4106414630012689, 0.0),
    },
    ("xyh-ood", 0, "evaluation"): {
        "peg": (0.13780955570635328, 0.47118718589730774, 1.1533860629080754),
        "socket": (-0.11105229681322751, 0.5858761463469727, -1.0635646123761369),
    },
    ("unreachable", 0, "demonstrations"): {
        "peg": (0.11744667844096758, 0.38524338098404864, -3.03774645687452),
        "socket": (0.2533175598000681, 0.6031888943194305, 0.6700123395200417),
    },
    ("unreachable", 7000, "evaluation"): {
        "peg": (0.09001905229488653, 0.5637143830679879, 1.6450154790172355),
        "socket": (0.2911980343863044, 0.40864202275213746, 0.27560483429152605),
    },
    ("unsafe", 0, "demonstrations"): {
        "peg": (0.16369616873214543, 0.45395734275277405, 0.0),
        "socket": (-0.19590264760638054, 0.40330552710570583, 0.0),
        "pole": (0.031327023920027244, 0.5825511154555443, 0.0),
    },
    ("unsafe", 7000, "evaluation"): {
        "peg": (0.17883140484675825, 0.5242864380458634, 0.0),
        "socket": (-0.12411402428340473, 0.4122929267021854, 0.0),
        "pole": (0.01967833146485995, 0.511765481699809, 0.0),
    },
}


@pytest.mark.parametrize(("key", "poses"), list(PINNED.items()), ids=lambda v: str(v))
def test_placements_are_the_ones_drawn_before(key: tuple, poses: dict) -> None:
    setup = sample_setup(*key)
    assert list(setup.objects) == list(poses)  # the same objects, in the same order
    for name, (x, y, yaw) in poses.items():
        pose = setup.pose(name)
        # exactly: the same numbers drawn in the same order
        assert (pose.x, pose.y, pose.yaw) == (x, y, yaw), (key, name)
    assert all(math.isfinite(p.x) for p in setup.objects.values())


def test_the_scene_builder_adds_a_declared_object(tmp_path: Path) -> None:
    """A free cylinder declared with `added:` is built into the scene and labelled: data only."""
    from dataclasses import replace

    from svip.cell.cell_config import cell_config
    from svip.cell.scene import SceneVariant, build_spec
    from svip.perception.labels import geom_label_table

    raw = declarations()
    raw["can"] = {
        "label": 30,
        "body": "can",
        "joint": "can_joint",
        "geoms": ["can"],
        "rest_z": 0.05,
        "shape": {"cylinder": {"radius": 0.03, "half_height": 0.05}},
        "graspable": True,
        "added": {
            "position": [0.0, 0.3],
            "mass": 0.2,
            "com_z": 0.0,
            "friction": [1.0, 0.005, 0.0001],
            "rgba": [0.2, 0.2, 0.9, 1.0],
        },
    }
    objects = load_object_registry(str(write_objects(tmp_path, raw)))
    cfg = replace(cell_config(), objects=objects)
    model = build_spec(SceneVariant(objects=("can",)), cfg).compile()
    assert model.geom("can").size[:2].tolist() == [0.03, 0.05]
    assert model.body("can").pos.tolist() == [0.0, 0.3, 0.05]
    labels = geom_label_table(model, load_perception_config(objects=objects).labels)
    assert labels[model.geom("can").id] == 30


def test_a_scene_variant_adds_only_declared_added_objects() -> None:
    from svip.cell.scene import SceneVariant, build_spec

    with pytest.raises(ValueError, match=r"unknown objects \['cup'\]"):
        build_spec(SceneVariant(objects=("cup",)))
    with pytest.raises(ValueError, match="'peg' is in the MJCF"):
        build_spec(SceneVariant(objects=("peg",)))
    assert SceneVariant(objects=("pole", "bin")) == SceneVariant(objects=("bin", "pole"))


def test_a_copy_is_learned_as_its_original_and_has_its_shape() -> None:
    objects = object_registry()
    assert objects["cube_5"].learned_as == "cube" and objects["cube"].learned_as == "cube"
    assert objects["cube_5"].shape == objects["cube"].shape
    twin = {**CUBE, "label": 11, "copy_of": "cube"}
    registry = ObjectRegistry.from_mapping({"cube": CUBE, "twin": twin})
    assert registry["twin"].learned_as == "cube"
    with pytest.raises(ConfigError, match="copy_of 'ghost' is not an object declared"):
        ObjectRegistry.from_mapping({"cube": CUBE, "twin": {**twin, "copy_of": "ghost"}})
    with pytest.raises(ConfigError, match="a copy of 'cube' has its shape"):
        bigger = {**twin, "shape": {"box": [0.03, 0.03, 0.03]}}
        ObjectRegistry.from_mapping({"cube": CUBE, "twin": bigger})
