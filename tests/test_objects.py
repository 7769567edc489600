"""The ten grasp objects: watertight surfaces, sizes and masses as documented, clouds on the surface."""

import mujoco
import numpy as np
import pytest
import trimesh

from envs.objects import OBJECTS, ObjectError, get_object
from envs.scenes import build_scene

PAPER_TABLE_1 = [
    "apple",
    "band_aid",
    "canister",
    "chip_tube",
    "cocoa_box",
    "earphone",
    "glove_box",
    "sheep",
    "sprayer",
    "wd40",
]


def test_the_paper_objects_in_table_order():
    assert list(OBJECTS) == PAPER_TABLE_1
    assert sum(o.paper_success for o in OBJECTS.values()) == 72  # the paper's 72 % average


@pytest.mark.parametrize("key", PAPER_TABLE_1)
def test_surface_is_watertight_and_cloud_lies_on_it(key):
    obj = get_object(key)
    mesh = obj.surface()
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)  # resting on the table
    points = obj.sample_points(512, seed=3)
    assert points.shape == (512, 3) and points.dtype == np.float32
    same, faces = trimesh.sample.sample_surface(mesh, 512, seed=3)
    np.testing.assert_allclose(points, same, atol=1e-6)
    # Each point lies on its triangle: on the plane, with barycentric coordinates in [0, 1].
    triangles = mesh.triangles[faces]
    offset = np.einsum("ij,ij->i", same - triangles[:, 0], mesh.face_normals[faces])
    assert np.abs(offset).max() < 1e-9
    bary = trimesh.triangles.points_to_barycentric(triangles, same)
    assert bary.min() > -1e-9 and bary.max() < 1 + 1e-9
    np.testing.assert_array_equal(points, obj.sample_points(512, seed=3))  # seeded


def test_object_in_a_scene_has_the_documented_mass_and_rests():
    obj = get_object("wd40")
    model = build_scene("hand_on_arm", lambda s: obj.add_to(s, pos=(0.5, 0.1, 0.0))).compile()
    body = model.body("object")
    assert model.body_subtreemass[body.id] == pytest.approx(0.25)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert data.xpos[body.id][2] == pytest.approx(0.0, abs=0.002)  # stands on the table


def test_unknown_object():
    with pytest.raises(ObjectError, match=r"unknown object 'banana'; expected one of \['apple'"):
        get_object("banana")
