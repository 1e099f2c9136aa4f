"""Scene dictionaries shared by the tests (pixel-centre cameras, lights)."""

import contextlib
import pathlib

import numpy as np

from mitsuba_phong.testing import Z  # the lab's z bound for Monte Carlo comparisons  # noqa: F401

import reference as ref

#: The repository's bundled scenes.
SCENES = pathlib.Path(__file__).parent.parent / "scenes"
WIDTH, HEIGHT, FOV = 64, 48, 40
EYE = np.array([0.0, 0.5, 5.0])
TARGET, UP = [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]
LIGHT = ([2.0, 3.0, 4.0], [1.0, 0.9, 0.8])
SKY, GROUND = [0.3, 0.4, 0.6], [0.2, 0.1, 0.0]

PLY = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nelement face {faces}\nproperty list uchar int vertex_indices\nend_header\n")
#: Mesh files that Mitsuba's loaders (and trimesh) crash or misreport on.
BROKEN_MESHES = {
    "empty.obj": b"", "empty.ply": b"", "empty.stl": b"",
    "binary.obj": bytes(range(256)) * 8, "binary.ply": bytes(range(256)) * 8,
    "binary.stl": bytes(range(256)) * 8,
    "nofaces.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "range.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n",
    "nofaces.ply": (PLY.format(faces=0) + "0 0 0\n1 0 0\n0 1 0\n").encode(),
    "range.ply": (PLY.format(faces=1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n").encode(),
    "truncated.ply": PLY.format(faces=1).replace("ascii", "binary_little_endian").encode(),
    "nofaces.stl": b"solid x\nendsolid x\n",
}



def sensor(mi, eye=EYE, width=WIDTH, height=HEIGHT, target=TARGET):
    """A perspective camera that takes one sample at each pixel centre."""
    return {
        "type": "perspective", "fov": FOV,
        "to_world": mi.ScalarTransform4f().look_at(origin=list(map(float, eye)),
                                                   target=list(map(float, target)), up=UP),
        "film": {"type": "hdrfilm", "width": width, "height": height,
                 "pixel_format": "rgb", "rfilter": {"type": "box"}},
        "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
    }


def rays(eye=EYE, width=WIDTH, height=HEIGHT, target=TARGET):
    return ref.pixel_centre_rays(eye, target, UP, FOV, width, height)


def point_light(position, colour):
    return {"type": "point", "position": list(position),
            "intensity": {"type": "rgb", "value": list(colour)}}


def scene(mi, shapes, lights=(LIGHT,), ambient=True, integrator=None, **sensor_args):
    d = {"type": "scene", "integrator": integrator or {"type": "course"},
         "sensor": sensor(mi, **sensor_args)}
    d.update({f"shape{i}": s for i, s in enumerate(shapes)})
    d.update({f"light{i}": point_light(*l) for i, l in enumerate(lights)})
    if ambient:
        d["env"] = {"type": "hemisphere", "sky": SKY, "ground": GROUND}
    return d


def render(mi, scene_or_dict, spp=0):
    scene = mi.load_dict(scene_or_dict) if isinstance(scene_or_dict, dict) else scene_or_dict
    return np.array(mi.render(scene, spp=spp), dtype=np.float64)


def assert_same_pixels(scene, spp, *images):
    """Renders of ``scene`` with ``spp`` samples (None: its sampler's) are
    equal bit for bit: claimed only where that holds by construction, under
    any thread scheduling (mitsuba_phong.rendering.reproducible: a box filter
    and a power-of-two count)."""
    from mitsuba_phong.rendering import reproducible

    assert reproducible(scene, spp), "bitwise equality is not guaranteed for this film and count"
    for image in images[1:]:
        np.testing.assert_array_equal(np.asarray(image), np.asarray(images[0]))


def luminance(rgb):
    """Mitsuba's luminance of linear sRGB (last axis)."""
    return np.asarray(rgb, np.float64) @ np.array([0.212671, 0.715160, 0.072169])


def rgb(value):
    return {"type": "rgb", "value": list(value)}


#: float32 angles: positions of magnitude ~5 carry 5·2^-24 ≈ 3e-7 absolute error,
#: and V, L, N are normalized from differences over distances >= 1, so each is
#: good to about 1e-6 rad (with margin for the frame transforms).
ANGLE_ERROR = 1e-6
#: The issue's absolute bound for interior pixels.
ABSOLUTE = 5e-5


def highlight_tolerance(N, V, L, s, lobe, spec_times_c):
    """The float32 error that x^s amplifies inside a highlight.

    x = cos α is computed from vectors good to ANGLE_ERROR, so it is off by
    about ANGLE_ERROR·sin α + 2^-24 (rounding of x itself); the relative error
    of x^s is s times that of x: |d(x^s)| = s·x^(s-1)·|dx|."""
    x = np.clip(ref.lobe_cosine(N, V, L, lobe), 0, 1)
    dx = ANGLE_ERROR * np.sqrt(1 - x * x) + 2.0 ** -24
    return (s * x ** max(s - 1, 0) * dx)[..., None] * spec_times_c


def kernels_over(mi, scene, key, values):
    """(render kernel hashes, images) of a render after each of ``values`` is
    given to the traverse ``key``: one hash for all of them when the parameter
    is a kernel input rather than a literal baked into the code."""
    params = mi.traverse(scene)
    hashes, images = [], []
    with kernel_history() as launched:
        for value in values:
            params[key] = value
            params.update()
            launched()  # the update's kernels are not the render's
            images.append(render(mi, scene))
            # the render kernel: the largest one launched
            kernels = [k for k in launched() if "operation_count" in k]
            hashes.append(max(kernels, key=lambda k: k["operation_count"])["hash"])
    return hashes, images


#: Debian's chromium, driven by Playwright (its own browser download needs the
#: network), with the arguments an offline machine needs (no sandbox: the
#: tests run as root): for the viewer's browser tests and latency benchmark.
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


#: How the command line's diagnostics on stderr begin (what renders, notes, an estimate).
DIAGNOSTICS = ("rendering ", "note: ", "mesh '", "measuring ", "estimated RMS error ")


def said(stderr: str) -> list[str]:
    """The lines of a command's stderr that are not diagnostics: its errors,
    warnings and closing line (and anything unforeseen, a traceback's too)."""
    return [line for line in stderr.strip().splitlines() if not line.startswith(DIAGNOSTICS)]


def model_file(folder, name: str, diffuse: str):
    """A models file (``--models``) registering the model ``name``, whose
    ``diffuse`` runs the Python statement ``diffuse``: a user's model that
    fails in its own code."""
    path = pathlib.Path(folder) / f"{name}.py"
    path.write_text("from mitsuba_phong.models import ShadingModel, register_model\n"
                    "class Model(ShadingModel):\n"
                    "    def diffuse(self, wi, wo, p):\n"
                    f"        {diffuse}\n"
                    f"register_model({name!r}, Model)\n")
    return path


@contextlib.contextmanager
def kernel_history():
    """drjit's kernel history on (and cleared) for the block, which gets
    ``launched()``: the kernels launched since the last call, as drjit's
    dicts, their LLVM IR under "ir" as text."""
    import drjit as dr

    def launched():
        kernels = dr.kernel_history()
        for k in kernels:
            if hasattr(k.get("ir"), "getvalue"):
                k["ir"] = k["ir"].getvalue()
        return kernels

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear
        yield launched
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
