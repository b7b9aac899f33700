"""The 3D view (prr_dyn.simulation.view): ``prr-dyn view`` and the
``animation.html`` of ``prr-dyn run``, checked in a real headless Chromium
(Debian's ``chromium``, driven by Playwright; .ci/run installs it): the page
loads offline with no console error and fetches nothing, it is not blank,
the actuated joints and loop closures are drawn in their colours, and two
animation times draw the moving body at different places, where the
forward kinematics puts it."""
from __future__ import annotations

import base64
import json
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn import cli
from prr_dyn.errors import InputValueError
from prr_dyn.simulation import view

DATA = Path(__file__).parent / "data" / "example_parallel_robots"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 800, "height": 600}


# ---------------------------------------------------------------------------
# the browser
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed "
                                   "(pip install -e '.[test]')")
    with tempfile.TemporaryDirectory() as profile, sync_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=FLAGS, headless=True, viewport=VIEWPORT)
        yield context
        context.close()


class Page:
    """A page opened from a file, with what it logged and requested."""

    def __init__(self, context, path: Path):
        self.page = page = context.new_page()
        self.errors, self.requests = [], []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.on("request", lambda r: self.requests.append(r.url))
        self.url = path.resolve().as_uri()
        page.goto(self.url)
        page.wait_for_function("window.prrDyn && window.prrDyn.ready", timeout=20000)
        # the legend and meshcat's controls off: what is left is the 3D canvas
        page.evaluate("document.getElementById('prr-legend').style.display = 'none';"
                      "window.prrDyn.viewer.gui.domElement.style.display = 'none';")
        self.frames()

    def frames(self):
        """Wait for two rendered animation frames."""
        self.page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")

    def pixels(self) -> np.ndarray:
        from io import BytesIO

        from PIL import Image
        return np.asarray(Image.open(BytesIO(self.page.screenshot())).convert("RGB"), int)

    def check_offline(self):
        assert self.errors == []
        # every request is the page itself or a data: URL decoded in the page
        assert [u for u in self.requests if u != self.url and not u.startswith("data:")] == []


def drawn(img: np.ndarray) -> np.ndarray:
    """Pixels that differ from the page background. The background is a
    vertical gradient, so each row's left-most pixel (the framing leaves the
    borders empty) is that row's background; 40 of 255 is far above the
    gradient's change across a row (none) and antialiasing noise."""
    return np.abs(img - img[:, :1, :]).max(axis=2) > 40


def colour_mask(img, lo, hi) -> np.ndarray:
    return np.all((img >= lo) & (img <= hi), axis=2)


#: The actuated-joint red (0xd62728) and loop magenta (0xd000d0) under the
#: viewer's lights: bounds wide enough for shading, narrow enough to exclude
#: the grey-blue links and the blue ellipsoids.
RED = ((120, 0, 0), (255, 90, 90))
MAGENTA = ((110, 0, 110), (255, 80, 255))


def test_view_stewart_offline_and_drawn(browser, tmp_path, capsys):
    out = tmp_path / "v.html"
    assert cli.main(["view", "stewart", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    p = Page(browser, out)
    p.check_offline()
    img = p.pixels()
    # not blank: the mechanism covers a real part of the canvas (it spans
    # about half its height); 2 % excludes a stray line or a lone marker
    assert drawn(img).mean() > 0.02
    # each marker covers hundreds of pixels at this size; 50 and 20 rule out
    # antialiasing fringes of other colours
    assert colour_mask(img, *RED).sum() > 50          # the six prismatic legs
    assert colour_mask(img, *MAGENTA).sum() > 20      # the five ball closures


def test_view_cassie_like_with_yaml(browser, tmp_path):
    urdf, yaml = DATA / "cassie_like" / "robot.urdf", DATA / "cassie_like" / "robot.yaml"
    out = tmp_path / "cassie.html"
    assert cli.main(["view", str(urdf), "--yaml", str(yaml), "--out", str(out)]) == 0
    text = out.read_text()
    # its URDF names meshes that the collection does not ship: the page says so
    assert "mesh files not drawn" in text and "pelvis.stl (not found)" in text
    p = Page(browser, out)
    p.check_offline()
    img = p.pixels()
    assert drawn(img).mean() > 0.02
    assert colour_mask(img, *RED).sum() > 50          # five actuated revolutes


# ---------------------------------------------------------------------------
# animation of a run
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def quad_run():
    from prr_dyn.simulation import runner
    return runner.simulate("ch5-quad", "pid")


def test_run_animation_moves(browser, quad_run, tmp_path):
    from prr_dyn.simulation import runner
    path = runner.write_animation(quad_run, tmp_path / "animation.html")
    mech, r = quad_run.setup.mech, quad_run.result
    body = mech.model.frames[mech.task_frame].parentJoint
    name = mech.model.names[body]
    # two times: the start and the key frame farthest from it
    keys = view.frame_indices(len(r.t))
    k2 = int(keys[np.argmax(np.linalg.norm(r.pose[keys, :2] - r.pose[0, :2], axis=1))])
    t1, t2 = 0.0, float(r.t[k2] - r.t[0])
    p = Page(browser, path)
    p.check_offline()
    assert p.page.evaluate("window.prrDyn.duration") == pytest.approx(r.duration)
    js_pose = ("(n => { const o = window.prrDyn.viewer.scene_tree.find(['meshcat', 'mechanism', n]).object;"
               " const v = o.position.clone(); const w = o.getWorldPosition(new MeshCat.THREE.Vector3());"
               " w.project(window.prrDyn.viewer.camera);"
               " return [v.x, v.y, v.z, (w.x + 1) / 2 * innerWidth, (1 - w.y) / 2 * innerHeight]; })")

    def at(t):
        p.page.evaluate(f"window.prrDyn.seek({t})")
        p.frames()
        return p.pixels(), np.array(p.page.evaluate(js_pose, name))

    img1, s1 = at(t1)
    img1b, _ = at(t1)
    img2, s2 = at(t2)
    # the body is where the forward kinematics of the run puts it at both
    # key frames: three.js stores key values and times in float32, ~6e-8 m
    # at positions below 1 m, plus the interpolation over a float32-rounded
    # time (~1e-7 s at the platform's < 1 m/s); 1e-6 m is ten times that
    data = mech.model.createData()
    for s, k in ((s1, 0), (s2, k2)):
        pin.forwardKinematics(mech.model, data, r.q_full[k])
        assert np.allclose(s[:3], data.oMi[body].translation, rtol=0, atol=1e-6)
    # the crop around the body, at both places on the screen
    x0, x1 = int(min(s1[3], s2[3])) - 60, int(max(s1[3], s2[3])) + 60
    y0, y1 = int(min(s1[4], s2[4])) - 60, int(max(s1[4], s2[4])) + 60
    crop = (slice(max(y0, 0), y1), slice(max(x0, 0), x1))
    # it moved on the screen: the path spans tens of millimetres, tens of
    # pixels at this framing; 5 pixels is well above a rounding of the projection
    assert np.hypot(*(s2[3:] - s1[3:])) > 5
    same = np.abs(img1[crop] - img1b[crop]).max(axis=2) > 40
    moved = np.abs(img1[crop] - img2[crop]).max(axis=2) > 40
    assert same.sum() == 0                               # one time, one picture
    # two times: the platform and its links drawn elsewhere change far more
    # than 100 pixels (a marker alone covers hundreds); a one-pixel jitter
    # along edges would not reach it
    assert moved.sum() > 100


def test_run_writes_animation_unless_told_not(quad_run, tmp_path, monkeypatch):
    from prr_dyn.simulation import runner
    # only the switch is under test here: the CSV and figures are test_baselines'
    monkeypatch.setattr(runner, "write_csv", lambda run, path: None)
    monkeypatch.setattr(runner, "write_figures", lambda run, out: [])
    paths = runner.write_outputs(quad_run, tmp_path / "with")
    assert paths["animation"] == tmp_path / "with" / "animation.html"
    assert "prrDyn" in paths["animation"].read_text()
    paths = runner.write_outputs(quad_run, tmp_path / "without", animation=False)
    assert paths["animation"] is None and not (tmp_path / "without" / "animation.html").exists()
    parse = cli.build_parser().parse_args
    assert parse(["run", "ch5-quad", "--no-animation"]).no_animation
    assert not parse(["run", "ch5-quad"]).no_animation


# ---------------------------------------------------------------------------
# the page without a browser
# ---------------------------------------------------------------------------

def commands(page: str) -> list[dict]:
    """The meshcat commands packed in a page."""
    import umsgpack
    packed = json.loads(re.search(r"var commands = (\[.*?\]);", page, re.S).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in packed]


def test_page_self_contained(prr):
    page = view.scene_html(prr)
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)\s*=", page, re.I)
    assert "@import" not in page and "url(http" not in page
    names = [c["path"] for c in commands(page) if c["type"] == "set_object"]
    for j in prr.actuated_joints:
        assert f"/meshcat/mechanism/{j}/joint (actuated)" in names
    for lf in prr.loop_frames:
        assert any(f"loop {lf.name} (pred)" in n for n in names)
        assert any(f"loop {lf.name} (succ)" in n for n in names)


def test_meshes_drawn_when_present(tmp_path):
    import trimesh
    from lxml import etree
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(0.02, 0.02, 0.1)).export(tmp_path / "meshes" / "arm.stl")
    trimesh.creation.icosphere(subdivisions=1, radius=0.03).export(tmp_path / "meshes" / "ball.obj")
    robot = etree.fromstring((Path(prr_dyn.__file__).parents[1] / "urdf" / "five_bar.urdf").read_bytes())
    for link, filename in (("proximal_1", "package://demo/meshes/arm.stl"),
                           ("distal_1", "meshes/ball.obj"),
                           ("distal_2", "package://demo/meshes/gone.stl")):
        vis = etree.SubElement(robot.find(f"link[@name='{link}']"), "visual")
        etree.SubElement(etree.SubElement(vis, "geometry"), "mesh", filename=filename)
    (tmp_path / "five_bar.urdf").write_bytes(etree.tostring(robot))
    page = view.scene_html(prr_dyn.load(tmp_path / "five_bar.urdf"))
    listed = page.split("mesh files not drawn")[1].split("<br>")[0]
    assert "package://demo/meshes/gone.stl (not found)" in listed
    assert "arm.stl" not in listed and "ball.obj" not in listed
    visual = {c["path"].rsplit("/", 1)[1]: c for c in commands(page)
              if c["type"] == "set_object" and "/visual/" in c["path"]}
    assert sorted(visual) == ["distal_1_0", "proximal_1_0"]
    # triangles (uint32 indices, 3 a face): a box has 12, an icosahedron
    # subdivided once 20 * 4 = 80
    for name, faces in (("proximal_1_0", 12), ("distal_1_0", 80)):
        index = visual[name]["object"]["geometries"][0]["data"]["index"]
        assert len(index["array"].data) // 4 == 3 * faces, name


def test_collada_meshes_of_example_robot_data():
    """The UR5 of example-robot-data (a test dependency) ships its DAE meshes
    under ``package://example-robot-data/robots/...`` names."""
    from importlib import metadata
    robots = Path(str(metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots")))
    urdf = robots / "ur_description" / "urdf" / "ur5_robot.urdf"
    tree = pin.buildModelFromUrdf(str(urdf))
    mech = prr_dyn.load(urdf, actuated=[tree.names[j] for j in range(1, tree.njoints)])
    page = view.scene_html(mech)
    assert "mesh files not drawn" not in page
    meshes = [c for c in commands(page) if c["type"] == "set_object" and "/visual/" in c["path"]]
    assert len(meshes) == urdf.read_text().count("<visual")        # one mesh per visual
    assert all(len(c["object"]["geometries"][0]["data"]["index"]["array"].data) > 0 for c in meshes)


def test_inertia_ellipsoid_recovers_semi_axes():
    # a solid ellipsoid of mass m and semi-axes (a, b, c) has I_x = m (b² + c²) / 5, ...
    m, axes = 2.5, np.array([0.3, 0.1, 0.05])
    inertia = m / 5 * np.diag([axes[1] ** 2 + axes[2] ** 2, axes[0] ** 2 + axes[2] ** 2,
                         axes[0] ** 2 + axes[1] ** 2])
    R = pin.exp3(np.array([0.3, -0.7, 0.2]))
    T, radii = view._inertia_ellipsoid(pin.Inertia(m, np.array([0.1, 0.2, 0.3]), R @ inertia @ R.T), 1e-6)
    # eigh of a well-conditioned 3×3: relative round-off ~1e-15, 1e-9 leaves margin
    order = np.argsort(radii)[::-1]
    assert np.allclose(radii[order], axes, rtol=1e-9)
    assert np.allclose(np.abs(T[:3, :3][:, order].T @ R), np.eye(3), atol=1e-9)
    assert np.allclose(T[:3, 3], [0.1, 0.2, 0.3])
    assert view._inertia_ellipsoid(pin.Inertia.Zero(), 1e-3) is None


def test_frame_indices():
    idx = view.frame_indices(1768)
    assert len(idx) == view.MAX_FRAMES and idx[0] == 0 and idx[-1] == 1767
    assert np.ptp(np.diff(idx)) <= 1                     # evenly strided
    assert list(view.frame_indices(5)) == [0, 1, 2, 3, 4]


def test_bad_input(prr, tmp_path, capsys):
    with pytest.raises(InputValueError, match="nq"):
        view.scene_html(prr, np.zeros(prr.model.nq + 1))
    with pytest.raises(InputValueError, match="NaN"):
        view.scene_html(prr, np.full(prr.model.nq, np.nan))
    q = np.repeat(prr.neutral[None], 3, axis=0)
    with pytest.raises(InputValueError, match="increasing"):
        view.animation_html(prr, [0.0, 0.1, 0.1], q)
    with pytest.raises(InputValueError, match="q_desired"):
        view.animation_html(prr, [0.0, 0.1, 0.2], q, q[:2])
    assert cli.main(["view", "prr", "--out", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_reproduce_links_animations(quad_run, tmp_path):
    from prr_dyn.thesis import reproduce
    md = reproduce.animations(tmp_path, {"ch5-quad": {"as": quad_run}}, [("ch5-quad", "as")])
    assert "- [ch5-quad, `as`](ch5-quad_as_animation.html)" in md
    assert "prrDyn" in (tmp_path / "ch5-quad_as_animation.html").read_text()
    labels = {label for label, _ in reproduce.ANIMATIONS}
    assert labels == {"ch5-quad", "stewart-6dof"}      # one per mechanism: P-R-R, Stewart


def test_page_states_closure_residual(prr):
    def residual(page):
        return float(re.search(r"largest closure residual at this configuration: ([^ ]+)", page).group(1))
    # at the assembled reference the loops close to the load's 1e-14 m (per
    # metre of L); shown with 2 digits
    assert residual(view.scene_html(prr)) <= 1e-13
    # moving the first slider 10 mm with the passive joints held translates
    # its chain, and what it carries, rigidly by 10 mm along the slider: a
    # loop it closes opens by that vector, whose largest world component
    # (the residual shown) is between 10/sqrt(3) = 5.77 mm and 10 mm; the
    # page rounds to two digits, hence 5.7 mm
    q = prr.neutral.copy()
    q[prr.idx_qa[0]] += 0.01
    assert 5.7e-3 <= residual(view.scene_html(prr, q)) <= 1.0e-2
