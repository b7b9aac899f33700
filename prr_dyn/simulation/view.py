"""A mechanism as one self-contained HTML page with a 3D view (meshcat).

:func:`scene_html` draws a :class:`~prr_dyn.model.mechanism.Mechanism` at one
configuration (``prr-dyn view``), :func:`animation_html` a motion with
play/pause and a time slider (the ``animation.html`` of ``prr-dyn run``).
The page works offline, opened as a file: meshcat's bundled viewer script
(three.js, MIT licence) is inlined and the scene is inlined as base64
msgpack commands, the ones meshcat's server would send; nothing is fetched.
Why meshcat: docs/viewer.md.

What is drawn, from the ``pin.Model``, the loop frames and the URDF's
``<visual>`` elements, nothing specific to one mechanism:

* every moving body (one per Pinocchio joint) as a *skeleton*: a cylinder
  from its joint origin to each point it carries (the origins of its child
  joints, its loop anchors, the task frame), plus its URDF ``<visual>``
  geometry (meshes read with trimesh, boxes, cylinders, spheres) when the
  files are there, else the ellipsoid of uniform density with the body's
  mass and inertia about its centre of mass; the page lists the mesh files
  it did not find;
* each joint as a cylinder along its axis (a box for a prismatic joint, a
  sphere for a multi-DoF one): red and larger for actuated joints, grey for
  passive ones;
* each loop closure as a magenta sphere at the predecessor anchor and a
  wireframe sphere around the successor anchor (they are concentric on an
  assembled configuration; the page states the largest closure residual);
* the task frame as axes (x red, y green, z blue), the world frame as
  smaller axes;
* for a motion, the path of the task frame's origin: desired (black) and
  actual (orange).
"""
from __future__ import annotations

import base64
import html
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError, PrrDynError

__all__ = ["scene_html", "animation_html", "write_html", "frame_indices", "MAX_FRAMES"]

#: Largest number of animation frames :func:`animation_html` keeps: the page
#: stays a few MB and the forward kinematics of the frames costs little.
MAX_FRAMES = 200

#: Colours (0xRRGGBB).
COLOURS = {"link": 0x8a9bb0, "inertia": 0x4f81bd, "actuated": 0xd62728, "passive": 0x555555,
           "loop": 0xd000d0, "visual": 0xb0b8c0, "desired": 0x000000, "actual": 0xff7f0e}

_ROOT = ("meshcat", "mechanism")


# --------------------------------------------------------------------------
# geometry from the model
# --------------------------------------------------------------------------

def _segment_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """4×4 placing meshcat's cylinder (axis y, centred) from point a to b."""
    d = b - a
    length = float(np.linalg.norm(d))
    y = d / length
    helper = np.array([1.0, 0, 0]) if abs(y[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, y)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = (a + b) / 2
    return T


def _placement(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _joint_axis(model: pin.Model, data: pin.Data, q: np.ndarray, j: int):
    """(kind, axis in the joint frame) of joint j: "revolute", "prismatic" or "multi"."""
    if model.nvs[j] != 1:
        return "multi", None
    J = pin.computeJointJacobian(model, data, q, j)[:, model.idx_vs[j]]   # LOCAL frame of j
    if np.linalg.norm(J[3:]) > 1e-12:
        return "revolute", J[3:] / np.linalg.norm(J[3:])
    return "prismatic", J[:3] / np.linalg.norm(J[:3])


def _inertia_ellipsoid(inertia: pin.Inertia, floor: float):
    """(4×4 placement in the body frame, semi-axes (m)) of the solid ellipsoid
    of uniform density with the body's mass and rotational inertia about its
    centre of mass (I_x = m (b² + c²)/5 ...), or None for a massless body.
    Semi-axes are at least ``floor`` (m) so that a flat body stays visible."""
    m = float(inertia.mass)
    if not m > 1e-9:
        return None
    moments, axes = np.linalg.eigh(inertia.inertia)
    sq = 5.0 / (2.0 * m) * (moments.sum() - 2.0 * moments)
    radii = np.sqrt(np.maximum(sq, floor ** 2))
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1
    return _placement(axes, inertia.lever), radii


def _resolve_mesh(filename: str, base: Path) -> Path | None:
    """The file a URDF mesh name points at, or None if there is none.

    ``package://pkg/a/b.stl`` names a file of a ROS package, whose folder
    prr-dyn does not know: it is looked up as ``pkg/a/b.stl``, then ``a/b.stl``,
    then ``b.stl`` (longest first) in the URDF's folder and its ancestors
    (nearest first). ``file://`` and plain names are taken as given, relative
    to the URDF's folder.
    """
    if filename.startswith("package://"):
        parts = Path(filename[len("package://"):].lstrip("/")).parts
        roots = [base, *list(base.parents)[:6]]
        candidates = (root / Path(*parts[k:]) for k in range(len(parts)) for root in roots)
    else:
        name = filename[len("file://"):] if filename.startswith("file://") else filename
        p = Path(name)
        candidates = iter([p if p.is_absolute() else base / p])
    return next((c for c in candidates if c.is_file()), None)


def _visuals(mech):
    """URDF ``<visual>`` elements per link: link name → list of
    (4×4 origin in the link frame, geometry element)."""
    from prr_dyn.model.description import _origin, parse_xml_safely
    desc = mech.description
    robot = parse_xml_safely(desc.urdf_xml, desc.source)
    out = {}
    for link in robot.findall("link"):
        for vis in link.findall("visual"):
            geom = vis.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            R, p = _origin(vis, desc.source)
            out.setdefault(link.get("name"), []).append((_placement(R, p), geom[0]))
    return out


def _visual_object(g, elem, base: Path, missing: list):
    """A meshcat geometry for one URDF geometry element, or None (the reason
    appended to ``missing`` for a mesh that is absent or unreadable)."""
    def floats(key, default):
        try:
            return [float(v) for v in (elem.get(key) or default).split()]
        except ValueError:
            return None
    if elem.tag == "box":
        size = floats("size", "")
        return (g.Box(size), np.eye(4)) if size and len(size) == 3 else None
    if elem.tag == "sphere":
        r = floats("radius", "")
        return (g.Sphere(r[0]), np.eye(4)) if r else None
    if elem.tag == "cylinder":        # URDF cylinder axis z, meshcat's y
        r, h = floats("radius", ""), floats("length", "")
        if not (r and h):
            return None
        T = np.eye(4)
        T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
        return g.Cylinder(h[0], r[0]), T
    if elem.tag != "mesh":
        return None
    filename = elem.get("filename") or ""
    path = _resolve_mesh(filename, base)
    if path is None:
        missing.append(f"{filename} (not found)")
        return None
    try:
        import trimesh
        mesh = trimesh.load(str(path), force="mesh")
        vertices, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)
    except Exception as exc:          # trimesh raises many types on a bad file
        missing.append(f"{filename} (unreadable: {type(exc).__name__})")
        return None
    if vertices.size == 0 or faces.size == 0:
        missing.append(f"{filename} (no triangles)")
        return None
    scale = floats("scale", "1 1 1") or [1.0, 1.0, 1.0]
    return g.TriangularMeshGeometry(vertices * np.asarray(scale[:3]), faces), np.eye(4)


# --------------------------------------------------------------------------
# the scene as meshcat commands
# --------------------------------------------------------------------------

class _Scene:
    """Collects meshcat commands (lowered dicts) under the root path."""

    def __init__(self):
        with warnings.catch_warnings():    # meshcat's package imports its zmq server (deprecated API)
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat.commands as c
            import meshcat.geometry as g
            from meshcat.path import Path as MPath
        self.c, self.g, self.MPath = c, g, MPath
        self.commands = []

    def path(self, *names):
        return self.MPath(_ROOT + tuple(str(n).replace("/", "_") for n in names))

    def put(self, names, geometry, material, T=None):
        self.commands.append(self.c.SetObject(geometry, material, self.path(*names)).lower())
        if T is not None:
            self.transform(names, T)

    def put_object(self, names, obj):
        self.commands.append(self.c.SetObject(obj, path=self.path(*names)).lower())

    def transform(self, names, T):
        self.commands.append(self.c.SetTransform(np.asarray(T, float), self.path(*names)).lower())

    def raw(self, cmd: dict):
        self.commands.append(cmd)

    def phong(self, colour, **kw):
        return self.g.MeshPhongMaterial(color=colour, **kw)


def _body_name(model, j: int) -> str:
    return "world" if j == 0 else model.names[j]


def _build_scene(mech, q0: np.ndarray):
    """The static part of the scene (geometry in body frames) and the notes
    for the page. Returns (scene, info)."""
    model = mech.model
    data = model.createData()
    L = mech.characteristic_length
    sc = _Scene()
    g = sc.g
    r_link, r_joint = 0.025 * L, 0.06 * L
    pin.framesForwardKinematics(model, data, q0)

    # points each body carries, in its joint frame
    carried = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        carried[model.parents[j]].append(model.jointPlacements[j].translation.copy())
    for lf in mech.loop_frames:
        for fid in (lf.pred_frame, lf.succ_frame):
            f = model.frames[fid]
            carried[f.parentJoint].append(f.placement.translation.copy())
    ft = model.frames[mech.task_frame]
    carried[ft.parentJoint].append(ft.placement.translation.copy())
    for f in model.frames:
        if f.type == pin.FrameType.FIXED_JOINT:
            carried[f.parentJoint].append(f.placement.translation.copy())

    link_mat = sc.phong(COLOURS["link"])
    for j, points in carried.items():
        k = 0
        for p in points:
            if np.linalg.norm(p) > 1e-9:
                sc.put((_body_name(model, j), "skeleton", k), g.Cylinder(float(np.linalg.norm(p)), r_link),
                       link_mat, _segment_transform(np.zeros(3), p))
                k += 1

    # visuals or inertia ellipsoids
    base = Path(mech.description.source).resolve().parent
    visuals = _visuals(mech)
    missing, with_visual = [], set()
    vis_mat = sc.phong(COLOURS["visual"], opacity=0.85)
    for link, items in visuals.items():
        if not model.existFrame(link, pin.FrameType.BODY):
            continue
        f = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        for k, (T_origin, elem) in enumerate(items):
            made = _visual_object(g, elem, base, missing)
            if made is None:
                continue
            geometry, T_intrinsic = made
            T = f.placement.homogeneous @ T_origin @ T_intrinsic
            sc.put((_body_name(model, f.parentJoint), "visual", f"{link}_{k}"), geometry, vis_mat, T)
            with_visual.add(f.parentJoint)
    inertia_mat = sc.phong(COLOURS["inertia"], opacity=0.35)
    for j in range(1, model.njoints):
        if j in with_visual:
            continue
        ell = _inertia_ellipsoid(model.inertias[j], 0.02 * L)
        if ell is not None:
            sc.put((_body_name(model, j), "inertia"), g.Ellipsoid(ell[1]), inertia_mat, ell[0])

    # joints
    act_mat, pas_mat = sc.phong(COLOURS["actuated"]), sc.phong(COLOURS["passive"])
    actuated = set(mech.actuated_joints)
    for j in range(1, model.njoints):
        kind, axis = _joint_axis(model, data, q0, j)
        is_act = model.names[j] in actuated
        mat, size = (act_mat, 1.6 * r_joint) if is_act else (pas_mat, r_joint)
        label = "actuated" if is_act else "passive"
        names = (model.names[j], f"joint ({label})")
        if kind == "multi":
            sc.put(names, g.Sphere(size), mat, np.eye(4))
        elif kind == "revolute":
            sc.put(names, g.Cylinder(2.5 * size, size), mat,
                   _segment_transform(-1.25 * size * axis, 1.25 * size * axis))
        else:
            T = _segment_transform(-1.5 * size * axis, 1.5 * size * axis)
            sc.put(names, g.Box([size, 3 * size, size]), mat, T)

    # loop closures
    loop_mat = sc.phong(COLOURS["loop"])
    ring_mat = sc.phong(COLOURS["loop"], wireframe=True)
    for lf in mech.loop_frames:
        fp, fs = model.frames[lf.pred_frame], model.frames[lf.succ_frame]
        sc.put((_body_name(model, fp.parentJoint), f"loop {lf.name} (pred)"), g.Sphere(0.8 * r_joint),
               loop_mat, fp.placement.homogeneous)
        sc.put((_body_name(model, fs.parentJoint), f"loop {lf.name} (succ)"), g.Sphere(1.4 * r_joint),
               ring_mat, fs.placement.homogeneous)

    # task frame and world axes
    sc.put_object((_body_name(model, ft.parentJoint), f"task frame {ft.name}"), g.triad(0.6 * L))
    sc.transform((_body_name(model, ft.parentJoint), f"task frame {ft.name}"), ft.placement.homogeneous)
    sc.put_object(("world", "world axes"), g.triad(0.25 * L))

    info = {"missing": missing, "n_visual_bodies": len(with_visual - {0}),
            "n_bodies": model.njoints - 1, "has_visuals": bool(visuals)}
    return sc, info


def _body_transforms(mech, data, q: np.ndarray) -> list:
    """oMi (4×4) of every moving joint at q."""
    pin.forwardKinematics(mech.model, data, q)
    return [data.oMi[j].homogeneous.copy() for j in range(1, mech.model.njoints)]


def _loop_points(mech, data, q):
    pin.framesForwardKinematics(mech.model, data, q)
    return [(data.oMf[lf.pred_frame].translation.copy(), data.oMf[lf.succ_frame].translation.copy())
            for lf in mech.loop_frames]


def _task_positions(mech, data, qs: np.ndarray) -> np.ndarray:
    out = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(mech.model, data, q)
        out[k] = data.oMf[mech.task_frame].translation
    return out


def _check_configurations(mech, qs, what: str) -> np.ndarray:
    qs = np.asarray(qs, float)
    if qs.ndim == 1:
        qs = qs[None, :]
    if qs.ndim != 2 or qs.shape[1] != mech.model.nq:
        raise InputValueError(f"{what}: expected configurations of {mech.model.nq} values "
                              f"(nq of {mech.name}), got an array of shape {np.shape(qs)}")
    if not np.all(np.isfinite(qs)):
        raise InputValueError(f"{what}: configurations contain NaN or infinite values")
    return qs


def _place_camera(sc: _Scene, points: np.ndarray, L: float) -> None:
    """Centre the mechanism on the viewer's origin (which the camera orbits),
    the camera at an oblique view that frames ``points``."""
    lo, hi = points.min(0), points.max(0)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.5 * L, 1e-3)
    T = np.eye(4)
    T[:3, 3] = -centre
    sc.transform((), T)
    # meshcat's grid (20 m, 0.5 m cells) and world axes do not scale with the mechanism;
    # its gradient background renders black in software WebGL: the page's colour shows instead
    for node in ("/Grid", "/Axes", "/Background"):
        sc.raw({"type": "set_property", "path": node, "property": "visible", "value": False})
    view = np.array([0.6, -0.8, 0.7])
    d = 2.2 * radius * view / np.linalg.norm(view)
    # the camera sits in meshcat's y-up "rotated" frame: world (x, y, z) is (x, z, -y) there
    sc.raw({"type": "set_property", "path": "/Cameras/default/rotated/<object>",
            "property": "position", "value": [float(d[0]), float(d[2]), float(-d[1])]})
    sc.raw({"type": "set_property", "path": "/Cameras/default/rotated/<object>",
            "property": "near", "value": float(radius * 1e-3)})
    sc.raw({"type": "set_property", "path": "/Cameras/default/rotated/<object>",
            "property": "far", "value": float(radius * 100)})


def _line(sc: _Scene, names, points: np.ndarray, colour: int):
    g = sc.g
    obj = g.Line(g.PointsGeometry(np.asarray(points, np.float32).T),
                 g.LineBasicMaterial(color=colour, linewidth=2, depthTest=False))   # drawn over bodies
    sc.put_object(names, obj)


# --------------------------------------------------------------------------
# the page
# --------------------------------------------------------------------------

def _viewer_script() -> str:
    import meshcat
    path = Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js"
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PrrDynError(f"meshcat's viewer script {path} is missing or unreadable "
                          f"({exc.strerror or exc}): reinstall meshcat") from None


def _listed(items, most: int = 8, rest: str = " (the controls' scene tree lists all)") -> str:
    """The first ``most`` of ``items``, escaped, joined by commas, and how many
    more there are (followed by ``rest``)."""
    shown = [html.escape(str(x)) for x in items[:most]]
    more = len(items) - len(shown)
    return ", ".join(shown) + (f" and {more} more{rest}" if more > 0 else "")


def _legend(mech, info, extra: list[str], clock: bool = False) -> str:
    model = mech.model
    loops = _listed([f"{lf.name} ({lf.kind})" for lf in mech.loop_frames]) or "none"
    rows = [f"<b>{html.escape(mech.name)}</b>: {mech.n} actuated, {mech.n_p} passive coordinates, "
            f"{len(mech.loop_frames)} loop(s)",
            f"<span style='color:#d62728'>&#9632;</span> actuated joints: {_listed(mech.actuated_joints)}",
            "<span style='color:#555'>&#9632;</span> passive joints",
            f"<span style='color:#d000d0'>&#9632;</span> loop closures (sphere: predecessor anchor, "
            f"wireframe: successor anchor): {loops}",
            f"task frame <b>{html.escape(model.frames[mech.task_frame].name)}</b>: axes x red, "
            "y green, z blue"]
    if info["n_visual_bodies"] == info["n_bodies"]:
        rows.append("bodies: the URDF's visual geometry")
    else:
        why = ("the URDF has no visual geometry" if not info["has_visuals"]
               else f"{info['n_bodies'] - info['n_visual_bodies']} of {info['n_bodies']} bodies have no "
                    "drawable visual")
        rows.append(f"bodies: skeleton (joint origins to what each body carries) and "
                    f"<span style='color:#4f81bd'>&#9632;</span> ellipsoids of equal inertia, "
                    f"where {why}")
    if info["missing"]:
        rows.append(f"mesh files not drawn ({len(info['missing'])}): "
                    + _listed(info["missing"], rest=""))
    rows += extra
    head = rows[0] + (" &nbsp; <span id='prr-time'></span>" if clock else "")
    return f"<summary>{head}</summary>" + "<br>".join(rows[1:])


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font: 12px sans-serif; background: linear-gradient(#ffffff, #d5dae2); }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#prr-legend {{ position: absolute; left: 8px; bottom: 8px; max-width: 45vw; padding: 4px 8px;
  background: rgba(255, 255, 255, 0.85); border-radius: 4px; line-height: 1.35; font-size: 11px;
  max-height: 40vh; overflow-y: auto; }}
#prr-legend summary {{ cursor: pointer; }}
#prr-time {{ font-weight: bold; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<details id="prr-legend" open>{legend}</details>
<script>
{viewer_script}
</script>
<script>
(function () {{
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  var commands = {commands};
  for (var i = 0; i < commands.length; i++) {{
    var raw = atob(commands[i]);
    var bytes = new Uint8Array(raw.length);
    for (var k = 0; k < raw.length; k++) bytes[k] = raw.charCodeAt(k);
    viewer.handle_command_bytearray(bytes);
  }}
  var duration = {duration};
  var label = document.getElementById("prr-time");
  if (duration > 0) {{
    viewer.gui.open();
    viewer.gui.__folders["Scene"].close();
    var tick = function () {{
      label.textContent = "t = " + viewer.animator.time.toFixed(3) + " s of " + duration.toFixed(3) + " s";
      requestAnimationFrame(tick);
    }};
    tick();
  }}
  // for scripts and tests: the viewer, the duration (s) and a seek that pauses
  window.prrDyn = {{ viewer: viewer, duration: duration,
    seek: function (t) {{ viewer.animator.pause(); viewer.animator.seek(t);
                          viewer.animator.display_progress(t); viewer.render(); }},
    ready: true }};
}})();
</script>
</body>
</html>
"""


def _pack(cmd: dict) -> bytes:
    """A lowered meshcat command as the msgpack bytes meshcat's server sends;
    meshcat's numpy arrays are ``umsgpack.Ext`` (typed-array extension
    codes), packed here with msgpack's compiled packer."""
    import msgpack
    import umsgpack

    def ext(obj):
        if isinstance(obj, umsgpack.Ext):
            return msgpack.ExtType(obj.type, obj.data)
        raise TypeError(f"cannot pack {type(obj).__name__}")
    return msgpack.packb(cmd, default=ext, use_bin_type=True)


def _page(mech, sc: _Scene, info, *, title: str, extra=(), duration: float = 0.0) -> str:
    import json
    packed = [base64.b64encode(_pack(cmd)).decode("ascii") for cmd in sc.commands]
    return _PAGE.format(title=html.escape(title), legend=_legend(mech, info, list(extra), duration > 0),
                        viewer_script=_viewer_script(), commands=json.dumps(packed),
                        duration=repr(float(duration)))


def scene_html(mech, q=None) -> str:
    """One HTML page (a string) drawing ``mech`` at configuration ``q``.

    Parameters
    ----------
    mech : Mechanism
    q : array_like of float, shape (nq,), optional
        Full configuration (m, rad; quaternions for spherical joints),
        default :attr:`~prr_dyn.model.mechanism.Mechanism.neutral`, the
        assembled reference configuration.

    Returns
    -------
    str
        A self-contained page: it references no script, style or file
        outside itself.

    Raises
    ------
    InputValueError
        ``q`` has the wrong size or non-finite values.
    """
    q = _check_configurations(mech, mech.neutral if q is None else q, "scene_html q")[0]
    sc, info = _build_scene(mech, q)
    from prr_dyn.model import closure
    data = mech.model.createData()
    transforms = _body_transforms(mech, data, q)
    for j, T in enumerate(transforms, start=1):
        sc.transform((mech.model.names[j],), T)
    pts = [T[:3, 3] for T in transforms]
    pts += [p for pair in _loop_points(mech, data, q) for p in pair]
    pts.append(data.oMf[mech.task_frame].translation)
    _place_camera(sc, np.array(pts), mech.characteristic_length)
    extra = []
    if mech.loop_frames:
        worst = float(np.abs(closure.residual(mech, data, q)).max())
        extra.append(f"largest closure residual at this configuration: {worst:.1e} (m, rad)")
    return _page(mech, sc, info, title=f"{mech.name}: prr-dyn view", extra=extra)


def frame_indices(n_samples: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """The samples an animation keeps.

    Parameters
    ----------
    n_samples : int
        Number of samples of the motion (at least 1).
    max_frames : int
        Largest number of frames (at least 2).

    Returns
    -------
    np.ndarray of int
        At most ``max_frames`` increasing indices, evenly strided, the first
        and the last sample included.

    Raises
    ------
    InputValueError
        ``n_samples`` < 1 or ``max_frames`` < 2.
    """
    if n_samples < 1 or max_frames < 2:
        raise InputValueError(f"frame_indices: need at least 1 sample and max_frames >= 2, got "
                              f"{n_samples} samples, max_frames {max_frames}")
    if n_samples <= max_frames:
        return np.arange(n_samples)
    return np.unique(np.round(np.linspace(0, n_samples - 1, max_frames)).astype(int))


def animation_html(mech, t, q_full, q_desired=None, *, title: str | None = None,
                   max_frames: int = MAX_FRAMES) -> str:
    """One HTML page (a string) animating ``mech`` through a motion.

    Parameters
    ----------
    mech : Mechanism
    t : array_like of float, shape (N,)
        Sample times (s), increasing.
    q_full : array_like of float, shape (N, nq)
        The closed configurations at ``t`` (m, rad), e.g.
        :attr:`~prr_dyn.simulation.simulator.SimResult.q_full`.
    q_desired : array_like of float, shape (N, nq), optional
        The desired closed configurations (e.g.
        :attr:`~prr_dyn.reference.trajectory.Reference.q_full`); the path
        of the task frame's origin is drawn for both.
    title : str, optional
        Page title and first legend line.
    max_frames : int
        At most this many animation frames (:func:`frame_indices`); the
        paths use every sample.

    Returns
    -------
    str
        A self-contained page with play/pause and a time slider (meshcat's
        "Animations" controls); animation time is the simulated time (s)
        from ``t[0]``.

    Raises
    ------
    InputValueError
        Shapes do not match, values are not finite or ``t`` does not increase.
    """
    q_full = _check_configurations(mech, q_full, "animation_html q_full")
    t = np.asarray(t, float).ravel()
    if len(t) != len(q_full) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputValueError(f"animation_html: t must be {len(q_full)} increasing finite times "
                              f"(one per configuration), got {len(t)} values")
    if q_desired is not None:
        q_desired = _check_configurations(mech, q_desired, "animation_html q_desired")
        if len(q_desired) != len(q_full):
            raise InputValueError(f"animation_html: q_desired has {len(q_desired)} samples, "
                                  f"q_full {len(q_full)}")
    idx = frame_indices(len(t), max_frames)
    sc, info = _build_scene(mech, q_full[0])
    data = mech.model.createData()
    model = mech.model
    import meshcat.animation as ma
    anim = ma.Animation()
    clips = {}
    points = []
    for k in idx:
        time = float(t[k] - t[0])
        for j, T in enumerate(_body_transforms(mech, data, q_full[k]), start=1):
            path = sc.path(model.names[j])
            if j not in clips:
                clips[j] = anim.clips[path] = ma.AnimationClip(fps=1)   # key times in seconds
            clips[j].set_property(time, "position", "vector3", [float(v) for v in T[:3, 3]])
            xyzw = pin.Quaternion(T[:3, :3]).coeffs()
            clips[j].set_property(time, "quaternion", "quaternion", [float(v) for v in xyzw])
            points.append(T[:3, 3])
    for j, T in enumerate(_body_transforms(mech, data, q_full[0]), start=1):
        sc.transform((model.names[j],), T)
    stride = max(1, len(t) // 2000)
    actual = _task_positions(mech, data, q_full[::stride])
    _line(sc, ("paths", "actual path"), actual, COLOURS["actual"])
    extra = ["<span style='color:#ff7f0e'>&#9632;</span> actual path of the task frame"]
    points += list(actual)
    if q_desired is not None:
        desired = _task_positions(mech, data, q_desired[::stride])
        _line(sc, ("paths", "desired path"), desired, COLOURS["desired"])
        extra.append("<span style='color:#000'>&#9632;</span> desired path of the task frame")
        points += list(desired)
    _place_camera(sc, np.array(points), mech.characteristic_length)
    import meshcat.commands as mc
    cmd = mc.SetAnimation(anim, play=True, repetitions=1).lower()
    sc.raw(cmd)
    duration = float(t[-1] - t[0])
    extra.append(f"{len(idx)} frames of {len(t)} samples; play, pause and time in the "
                 "controls' Animations folder (top right)")
    title = title or f"{mech.name}: prr-dyn animation"
    return _page(mech, sc, info, title=title, extra=[html.escape(title)] + extra, duration=duration)


def write_html(path, page: str) -> Path:
    """Write a page from :func:`scene_html` or :func:`animation_html`.

    Raises
    ------
    InputValueError
        ``path`` is an existing directory.
    PrrDynError
        The file cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise InputValueError(f"--out {path}: is a directory, expected an .html file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise PrrDynError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


# --------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------

def _cli(args) -> int:
    from prr_dyn.model.mechanism import load
    mech = load(args.model, args.yaml)
    path = write_html(Path(args.out) if args.out else Path(f"{mech.name}-view.html"), scene_html(mech))
    print(f"{mech!r}")
    print(f"wrote {path}")
    return 0


def add_subparser(sub) -> None:
    """Register ``prr-dyn view MODEL [--yaml FILE] [--out FILE.html]``."""
    p = sub.add_parser("view", help="write a self-contained HTML page with the assembled "
                                    "mechanism in 3D (docs/viewer.md)")
    p.add_argument("model", nargs="?", default="prr",
                   help="built-in name (prr, five_bar, five_bar_yaml, stewart, delta) or URDF path")
    p.add_argument("--yaml", default=None, help="Extended-URDF YAML side file")
    p.add_argument("--out", default=None, help="the .html file to write (default <model>-view.html)")
    p.set_defaults(func=_cli)
