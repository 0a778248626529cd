"""Scenes as plain data: files, units, the .RAW importer, standard scenes, random families."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scenes
from scenes import SceneFileError

STANDARD = ["airbox", "benchmark", "clouded", "conveyor", "table"]


def test_standard_scenes_are_listed_and_load():
    assert scenes.names() == STANDARD
    for name in STANDARD:
        scene = scenes.load(name)
        assert scene.name == name
        floor = scene["floor"]
        lo, hi = floor.aabb()
        assert hi[2] == pytest.approx(0.0, abs=1e-12)  # the floor's top is the base plane
        assert lo[0] < -1 and hi[0] > 1


def test_airbox_is_appendix_b1_in_decimetres():
    mesh = scenes.load("airbox")["airbox"].mesh
    assert len(mesh.faces) == 36  # 36 lines, 12 triangles a box
    assert len(mesh.parts) == 3  # three boxes
    # First vertex of the file, 3.713757 dm -> 0.3713757 m.
    assert np.any(np.all(np.isclose(mesh.vertices, [0.3713757, 0.2738049, 0.0414542], atol=1e-6), axis=1))
    # Every box is within the robot's 0.81 m reach of the base (in metres it would be metres away).
    for part in mesh.parts:
        centre = mesh.vertices[part].mean(axis=0)
        assert np.linalg.norm(centre) < 0.81


def test_units_scale_every_length(tmp_path):
    path = tmp_path / "mm.toml"
    path.write_text(
        'unit = "mm"\n[[object]]\nname = "b"\ntype = "box"\nsize = [100, 200, 300]\nposition = [500, 0, 150]\n'
        '[[object]]\nname = "c"\ntype = "cylinder"\nradius = 50\nheight = 400\nunit = "dm"\n'
    )
    scene = scenes.load(str(path))
    assert scene["b"].size == pytest.approx((0.1, 0.2, 0.3))
    assert scene["b"].position == pytest.approx((0.5, 0.0, 0.15))
    assert scene["c"].size == pytest.approx((5.0, 40.0))  # the object's own unit wins


def test_orientation_from_rpy_degrees(tmp_path):
    path = tmp_path / "rot.toml"
    path.write_text('[[object]]\nname = "b"\ntype = "box"\nsize = [1, 0.1, 0.1]\nrpy_deg = [0, 0, 90]\n')
    lo, hi = scenes.load(str(path))["b"].aabb()
    np.testing.assert_allclose(hi - lo, [0.1, 1.0, 0.1], atol=1e-12)


def test_obj_and_stl_meshes_load(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=(0.2, 0.3, 0.4))
    for suffix in ("obj", "stl"):
        box.export(tmp_path / f"b.{suffix}")
        (tmp_path / f"s_{suffix}.toml").write_text(
            f'[[object]]\nname = "m"\ntype = "mesh"\nfile = "b.{suffix}"\nposition = [0.5, 0, 0.2]\n'
        )
        obj = scenes.load(str(tmp_path / f"s_{suffix}.toml"))["m"]
        lo, hi = obj.aabb()
        np.testing.assert_allclose(hi - lo, [0.2, 0.3, 0.4], atol=1e-6)
        assert len(obj.mesh.parts) == 1


@pytest.mark.parametrize(
    "lines, message",
    [
        ("1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8\n", r"line 2: expected 9 numbers .* found 8"),
        ("1 2 3 4 5 6 7 8 9\n1 2 3 4 five 6 7 8 9\n", r"line 2: 'five' is not a number"),
        ("\n\n", "no triangles"),
    ],
)
def test_malformed_raw_names_file_and_line(tmp_path, lines, message):
    raw = tmp_path / "env.raw"
    raw.write_text(lines)
    with pytest.raises(SceneFileError, match=message) as info:
        scenes.read_raw(raw)
    assert str(raw) in str(info.value)


@pytest.mark.parametrize(
    "body, message",
    [
        ('[[object]]\nname = "x"\ntype = "cone"\n', "object 'x': 'type' must be one of"),
        ('[[object]]\nname = "x"\ntype = "box"\nsize = [1, -2, 1]\n', "object 'x': 'size' must be positive"),
        ('[[object]]\nname = "x"\ntype = "sphere"\nradius = 0\n', "'radius' must be positive"),
        ('[[object]]\nname = "x"\ntype = "box"\nsize = [1, 1]\n', "'size' must be a list of 3"),
        ('[[object]]\nname = "x"\ntype = "mesh"\nfile = "missing.raw"\n', "missing.raw: mesh file does not exist"),
        ('unit = "furlong"\n', "'unit' must be one of"),
        ('[[object]]\nname = "x"\ntype = "box"\nsize = [1, 1, 1]\ncolour = [1, 0, 0, 1]\n', "unknown key"),
        ('[[object]]\nname = "x"\ntype = "box"\nsize = [1,1,1]\n[[object]]\nname = "x"\ntype = "box"\nsize = [1,1,1]\n',
         "names must be unique"),
        ("[[object]\n", "not valid TOML"),
    ],
)
def test_malformed_scene_file_names_file_and_key(tmp_path, body, message):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(SceneFileError, match=message) as info:
        scenes.load(str(path))
    assert "bad.toml" in str(info.value) or "missing.raw" in str(info.value)


@pytest.mark.parametrize("body", [b"", b"\n  \n", b"# a comment, nothing else\n"])
def test_an_empty_scene_file_is_refused_not_planned_in_as_an_empty_cell(tmp_path, body):
    # hostile report S4: a zero-byte file loaded as a scene of 0 objects and plan.py found "Exact solution"
    path = tmp_path / "e.txt"
    path.write_bytes(body)
    with pytest.raises(SceneFileError, match="empty scene file") as info:
        scenes.load(str(path))
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_a_binary_scene_file_is_named_and_a_named_cell_without_objects_loads(tmp_path):
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\x80\x99\x00binary")
    with pytest.raises(SceneFileError, match="not UTF-8 text") as info:
        scenes.load(str(binary))
    assert str(binary) in str(info.value)
    bare = tmp_path / "bare.toml"
    bare.write_text('name = "bare"\n')
    assert scenes.load(str(bare)).objects == ()


def test_missing_scene_and_unknown_name():
    with pytest.raises(SceneFileError, match="does not exist"):
        scenes.load("/nonexistent/cell.toml")
    with pytest.raises(SceneFileError, match="standard scenes: airbox"):
        scenes.load("spaceship")


@pytest.mark.parametrize("family", ["table", "conveyor", "shelf", "pillars"])
def test_random_scene_is_seeded_and_varies(family):
    a, b, c = scenes.random_scene(family, 7), scenes.random_scene(family, 7), scenes.random_scene(family, 8)

    def signature(scene):
        return [(o.name, o.type, np.round(o.size, 12).tolist(), np.round(o.position, 12).tolist()) for o in scene.objects]

    assert signature(a) == signature(b)
    assert signature(a) != signature(c)
    assert len(a) > 1  # more than the floor


@pytest.mark.parametrize("family", ["table", "conveyor", "shelf", "pillars"])
def test_random_scene_keeps_out_of_the_robot(family):
    for seed in range(100):
        for obj in scenes.random_scene(family, seed).objects:
            assert obj.role == "floor" or not scenes.intersects_keep_out(obj), (family, seed, obj.name)


def test_random_scene_rejects_bad_arguments():
    with pytest.raises(ValueError, match="families: conveyor, pillars, shelf, table"):
        scenes.random_scene("kitchen", 0)
    with pytest.raises(ValueError, match="non-negative integer"):
        scenes.random_scene("table", -1)
    with pytest.raises(ValueError, match="non-negative integer"):
        scenes.random_scene("table", math.nan)


@pytest.mark.parametrize("family", ["table", "conveyor", "shelf", "pillars"])
def test_random_scenes_are_never_just_a_floor(family):
    assert min(len(scenes.random_scene(family, seed)) for seed in range(200)) > 2


def test_a_raw_mesh_without_any_triangle_area_is_refused(tmp_path):
    # hostile report F8: a triangle with three equal corners was accepted as an obstacle of no volume
    flat = tmp_path / "flat.raw"
    flat.write_text("1 1 1 1 1 1 1 1 1\n0 0 0 1 0 0 2 0 0\n")
    with pytest.raises(scenes.SceneFileError, match="flat.raw: no triangle of the file has an area"):
        scenes.read_raw(flat)
    ok = tmp_path / "ok.raw"  # one degenerate triangle beside a real one is a mesh like many CAD exports
    ok.write_text("1 1 1 1 1 1 1 1 1\n0 0 0 1 0 0 0 1 0\n")
    assert len(scenes.read_raw(ok).faces) >= 1


def test_a_folder_given_as_a_scene_robot_or_policy_file_says_it_is_a_folder(tmp_path):
    # hostile report M4: a folder was reported as a file that "does not exist"
    from envs import Robot
    from learning.policy import Policy, PolicyFileError

    with pytest.raises(scenes.SceneFileError, match="is a folder, not a scene file"):
        scenes.load(str(tmp_path))
    with pytest.raises(ValueError, match="is a folder, not a robot file"):
        Robot.load(str(tmp_path))
    with pytest.raises(PolicyFileError, match="is a folder, not a policy file"):
        Policy(tmp_path, Robot.load("irb140"))


def test_a_binary_yaml_scene_mbm_file_or_robot_file_is_named(tmp_path):
    # hostile report M1 (the YAML and robot-file cases): a binary file gave a bare UnicodeDecodeError
    from envs import Robot
    from scenes import mbm

    blob = bytes(range(128, 256)) * 2
    (tmp_path / "s.yaml").write_bytes(blob)
    (tmp_path / "r.toml").write_bytes(blob)
    with pytest.raises(scenes.SceneFileError, match="s.yaml: not a YAML file"):
        scenes.load(str(tmp_path / "s.yaml"))
    with pytest.raises(scenes.SceneFileError, match="s.yaml: not a YAML file"):
        mbm.read_queries(tmp_path / "s.yaml")
    with pytest.raises(ValueError, match="r.toml: not a robot file"):
        Robot.load(str(tmp_path / "r.toml"))
