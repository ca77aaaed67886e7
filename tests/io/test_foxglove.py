"""Scene messages: a large mesh goes to the archive as a ModelPrimitive with a binary STL, not a triangle list."""

from __future__ import annotations

import base64
import io
import json
from dataclasses import dataclass

import jsonschema
import numpy as np
import trimesh
from numpy.typing import NDArray

from uavplan.io import foxglove


@dataclass
class Mesh:
    name: str
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]


def test_a_large_mesh_is_a_model_primitive_that_an_stl_reader_reads_back():
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=4.0)  # 81,920 triangles
    sphere.apply_translation([10.0, -5.0, 4.0])
    big = Mesh("dome", np.asarray(sphere.vertices), np.asarray(sphere.faces, np.int64))
    cube = trimesh.creation.box((1, 1, 1))
    small = Mesh("crate", np.asarray(cube.vertices), np.asarray(cube.faces, np.int64))
    assert len(big.faces) > foxglove.MODEL_TRIANGLES > len(small.faces)
    msg = foxglove.scene_update([big, small], {}, 1_000_000_000)
    jsonschema.validate(msg, json.loads(foxglove.schema("foxglove.SceneUpdate")))
    dome, crate = msg["entities"]
    assert dome["triangles"] == [] and len(dome["models"]) == 1 and len(crate["triangles"]) == 1
    model = dome["models"][0]
    assert model["media_type"] == "model/stl" and model["url"] == ""
    # an independent reader (trimesh's STL loader) gets the same triangles, to float32 precision
    back = trimesh.load(io.BytesIO(base64.b64decode(model["data"])), file_type="stl", process=False)
    np.testing.assert_allclose(np.asarray(back.triangles), big.vertices[big.faces], atol=1e-5)
    np.testing.assert_allclose(foxglove.model_triangles(model), big.vertices[big.faces], atol=1e-5)
    # the STL is 50 bytes a triangle: far smaller than the same triangles as JSON points
    as_points = len(json.dumps(foxglove._points(big.vertices[big.faces].reshape(-1, 3))))
    assert len(model["data"]) < 0.5 * as_points
