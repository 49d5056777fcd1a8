import numpy as np
import pytest
import trimesh

from bimanual.errors import InvalidInputError
from bimanual.geometry.collision import Body, box_geometry, collide, distance, mesh_geometry, table_body
from bimanual.geometry.objects import ObjectModel, catalogue, catalogue_object, load_mesh_object
from bimanual.kinematics.hands import hand_model
from bimanual.spatial import pose, rotation_about


def test_catalogue_objects_are_watertight_with_their_masses():
    for name, spec in catalogue().items():
        item = catalogue_object(name)
        assert item.mesh.is_watertight, name
        assert item.mass == spec["mass"] and item.radius > 0
    cylinder = catalogue_object("cylinder_193g")
    assert cylinder.mesh.volume == pytest.approx(np.pi * 0.025**2 * 0.2, rel=0.01)
    np.testing.assert_allclose(cylinder.size, [0.05, 0.05, 0.2], atol=1e-3)


def test_surface_samples_have_inward_normals():
    item = catalogue_object("milk_box")
    points, normals = item.surface_samples(500)
    # trimesh's signed distance is positive inside: a step along the inward normal enters
    assert np.all(trimesh.proximity.signed_distance(item.mesh, points + 0.002 * normals) > 0)
    assert np.all(trimesh.proximity.signed_distance(item.mesh, points - 0.002 * normals) < 0)


def test_the_narrowest_antipodal_width_against_analytic_shapes():
    """A box's is its thinnest side (a tilted chord is longer); a cylinder's lies between the
    chord tilted to the friction cone's rim, 2 r cos(atan mu), and the diameter; a ring's is
    its wall, and a mug's its handle, not its body."""
    def width(mesh, friction=0.5):
        return ObjectModel("shape", mesh, 0.1, np.asarray(mesh.center_mass), friction).narrowest_width()

    assert width(trimesh.creation.box(extents=(0.03, 0.05, 0.07))) == pytest.approx(0.03, abs=1e-6)
    radius, friction = 0.025, 0.5
    cylinder = width(trimesh.creation.cylinder(radius=radius, height=0.2, sections=256), friction)
    assert 2 * radius * np.cos(np.arctan(friction)) * (1 - 1e-3) <= cylinder <= 2 * radius
    assert cylinder < 2 * radius * 0.99                      # the tilted chords count
    ring = trimesh.creation.annulus(r_min=0.04, r_max=0.05, height=0.1, sections=256)
    assert width(ring) == pytest.approx(0.01, rel=0.01)
    mug = catalogue_object("coffee_mug")
    assert mug.narrowest_width() < 0.2 * min(mug.size)


def test_user_meshes_are_scaled_checked_and_repaired(tmp_path):
    box = trimesh.creation.box(extents=[40.0, 60.0, 100.0])            # millimetres
    path = tmp_path / "box.stl"
    box.export(path)
    with pytest.raises(InvalidInputError, match="scale"):
        load_mesh_object(path, mass=0.2)
    item = load_mesh_object(path, scale=0.001, density=1000.0)
    assert item.mass == pytest.approx(1000 * 0.04 * 0.06 * 0.1)
    holed = box.copy()
    holed.update_faces(np.arange(len(holed.faces)) != 0)
    holed_path = tmp_path / "holed.stl"
    holed.export(holed_path)
    assert load_mesh_object(holed_path, scale=0.001, mass=0.1).mesh.is_watertight
    open_sheet = trimesh.Trimesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0.05]],
                                 faces=[[0, 1, 2], [1, 3, 2]])
    sheet_path = tmp_path / "sheet.obj"
    open_sheet.export(sheet_path)
    with pytest.raises(InvalidInputError, match="watertight"):
        load_mesh_object(sheet_path, mass=0.1)
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(InvalidInputError):
        load_mesh_object(tmp_path / "empty.stl", mass=0.1)
    with pytest.raises(InvalidInputError, match="mass"):
        load_mesh_object(path, scale=0.001)


def test_fcl_distances_against_the_analytic_gap():
    first = Body(box_geometry([0.1, 0.1, 0.1]))
    second = Body(box_geometry([0.1, 0.1, 0.1]), pose(np.eye(3), [0.25, 0, 0]))
    gap, on_first, on_second = distance(first, second)
    assert gap == pytest.approx(0.15) and on_first[0] == pytest.approx(0.05) and on_second[0] == pytest.approx(0.2)
    second.move(pose(rotation_about([0, 0, 1], np.pi / 4), [0.12, 0, 0]))
    assert collide(first, second)                  # the rotated corner reaches x = 0.12 - 0.0707
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    ball = Body(mesh_geometry(sphere.vertices, sphere.faces), pose(np.eye(3), [0, 0, 0.3]))
    assert distance(first, ball)[0] == pytest.approx(0.3 - 0.05 - 0.05, abs=1e-3)


def test_hand_hand_and_hand_table_collisions_are_seen():
    right = hand_model("allegro_right")
    left = hand_model("allegro_left")
    q_right = right.configuration(right.preshape("open"))
    q_left = left.configuration(left.preshape("open"))

    def overlapping(offset):
        right.place(pose(np.eye(3), [0, 0, 0]), q_right)
        left.place(pose(np.eye(3), offset), q_left)
        return any(collide(a.body, b.body) for a in right.geometries for b in left.geometries)

    assert overlapping([0.0, 0.0, 0.01])            # two palms in one place
    assert not overlapping([0.0, 0.0, 0.6])
    table = table_body(height=0.0)
    right.place(pose(np.eye(3), [0, 0, 0.3]), q_right)
    assert not any(collide(g.body, table) for g in right.geometries)
    right.place(pose(np.eye(3), [0, 0, 0.05]), q_right)     # the palm box reaches 0.095 below its frame
    assert any(collide(g.body, table) for g in right.geometries)


def test_a_mesh_with_a_vertex_that_is_not_finite_is_refused_not_repaired(tmp_path):
    """A NaN vertex would be dropped by processing, and the object moved (its centre of mass
    millimetres away): refused, naming the vertex."""
    box = trimesh.creation.box(extents=(0.05, 0.06, 0.07))
    lines = ["solid broken"]
    for k, triangle in enumerate(box.triangles):
        lines.append("facet normal 0 0 0\n outer loop")
        for j, vertex in enumerate(triangle):
            x, y, z = ("nan", vertex[1], vertex[2]) if (k, j) == (3, 1) else vertex
            lines.append(f"  vertex {x} {y} {z}")
        lines.append(" endloop\nendfacet")
    lines.append("endsolid broken")
    path = tmp_path / "broken.stl"
    path.write_text("\n".join(lines))
    with pytest.raises(InvalidInputError, match="not finite"):
        load_mesh_object(path, mass=0.2)


def test_standoffs_must_be_lengths_from_zero_to_a_metre():
    from bimanual.synthesis.approach import ApproachParameters

    for standoffs in ((-1.0,), (0.01, 5.0)):
        with pytest.raises(InvalidInputError, match="standoff"):
            ApproachParameters(standoffs=standoffs)
