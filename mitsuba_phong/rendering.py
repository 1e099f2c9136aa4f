"""Rendering helpers shared by the command line and by users' scripts: a
pixel-centre sensor for rasterizer parity and atomic EXR/PNG output."""

from __future__ import annotations

import os
import tempfile
import threading

import drjit as dr
import mitsuba as mi
import numpy as np


def pixel_center_sensor(sensor: mi.Sensor) -> mi.Sensor:
    """A copy of a perspective ``sensor`` that takes exactly one sample at each
    pixel centre into its own pixel (box filter, unjittered 1-spp stratified
    sampler), as an OpenGL rasterizer shades one fragment per pixel centre."""
    if sensor.class_name() != "PerspectiveCamera":
        raise ValueError(f"pixel centres need a 'perspective' sensor, the scene has "
                         f"{sensor.class_name()}")
    params = mi.traverse(sensor)
    width, height = (int(v) for v in sensor.film().size())
    to_world = np.array(params["to_world"].matrix, dtype=np.float64).reshape(4, 4)

    def scalar(key):  # Python floats or width-1 JIT arrays
        value = params[key]
        return float(value if isinstance(value, (int, float)) else dr.ravel(value)[0])

    return mi.load_dict({
        "type": "perspective",
        "fov": scalar("x_fov"),
        "fov_axis": "x",
        "near_clip": scalar("near_clip"),
        "far_clip": scalar("far_clip"),
        "principal_point_offset_x": scalar("principal_point_offset_x"),
        "principal_point_offset_y": scalar("principal_point_offset_y"),
        "to_world": mi.ScalarTransform4f(to_world),
        "film": {"type": "hdrfilm", "width": width, "height": height,
                 "pixel_format": "rgb", "rfilter": {"type": "box"}},
        "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
    })


_LOCKS_LOCK = threading.Lock()
_SCENE_LOCKS: dict[int, threading.Lock] = {}


def _scene_lock(scene) -> threading.Lock:
    with _LOCKS_LOCK:
        return _SCENE_LOCKS.setdefault(id(scene), threading.Lock())


def power_of_two_parts(n: int) -> list[int]:
    """``n`` as a sum of distinct powers of two, largest first (10 -> [8, 2])."""
    return [1 << bit for bit in reversed(range(n.bit_length())) if n >> bit & 1]


def render(scene: mi.Scene, spp: int | None = None, pixel_centers: bool = False, seed: int = 0):
    """Render the scene's first sensor (``spp`` overrides its sampler's count;
    ``pixel_centers`` takes one sample at each pixel centre instead).

    With a box filter the result is bitwise the same on every run and from any
    thread: drjit's CPU backend adds a pixel's samples with atomics, in an
    order that varies between runs when a thread block boundary splits them,
    which a power-of-two sample count never does. Other counts are rendered
    as power-of-two passes (10 = 8 + 2) combined in a fixed order. Wider
    filters spread samples over neighbouring pixels and stay ~1 ulp apart."""
    if not scene.sensors():
        raise ValueError("the scene has no sensor; add a <sensor> (e.g. type=\"perspective\")")
    sensor = scene.sensors()[0]
    if pixel_centers:
        return mi.render(scene, sensor=pixel_center_sensor(sensor), spp=1, seed=seed)
    # mi.render(spp=n) sets the sensor's sampler to n: renders of one scene
    # take turns, and leave the scene's own count as it was
    with _scene_lock(scene):
        sampler = sensor.sampler()
        scene_spp = sampler.sample_count()
        parts = power_of_two_parts(spp or scene_spp)
        image = None
        try:
            for k, part in enumerate(parts):
                # seeds of the passes: distinct, and the first one is the caller's
                pass_image = mi.render(scene, sensor=sensor, spp=part,
                                       seed=(seed + k * 0x9E3779B9) & 0xFFFFFFFF)
                weighted = pass_image * (part / sum(parts)) if len(parts) > 1 else pass_image
                image = weighted if image is None else image + weighted
                dr.eval(image)  # before the next pass reuses the film's storage
        finally:
            sampler.set_sample_count(scene_spp)
    return image


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str, write) -> None:
    """Call ``write(temporary_path)`` and rename the result onto ``path``: an
    error or Ctrl-C leaves any earlier file intact and no partial file."""
    folder = os.path.dirname(os.path.abspath(path))
    suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a render should get
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_images(image, exr_path: str) -> tuple[str, str]:
    """Write a rendered RGB(A) tensor as a float EXR and an 8-bit sRGB PNG
    preview beside it (same name, .png), each atomically. Returns both paths."""
    bitmap = mi.Bitmap(image)
    png_path = os.path.splitext(exr_path)[0] + ".png"
    preview = bitmap.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True)
    atomic_write(exr_path, lambda tmp: bitmap.write(tmp, mi.Bitmap.FileFormat.OpenEXR))
    atomic_write(png_path, lambda tmp: preview.write(tmp, mi.Bitmap.FileFormat.PNG))
    return exr_path, png_path
