"""The course integrator against an OpenGL rasterizer drawing the same mesh
with the course shader: Mesa's llvmpipe (CPU) through moderngl and a headless
EGL context, 512², one sample per pixel centre. Optional: it needs

    apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1
    .venv/bin/pip install moderngl

and says "skipped" without them. Target from the issue: course time per frame
in sweep mode / OpenGL time per frame <= 1.0. Also reports how far the two
images are apart at the pixel centres (rasterizer parity).

    .venv/bin/python benchmarks/opengl.py [--smoke]
"""

import common
import numpy as np

import mitsuba_phong

EYE, TARGET, UP, FOV = np.array([0, 0.6, 4.5]), np.zeros(3), np.array([0, 1.0, 0]), 35.0
LIGHT, C = np.array([3.0, 4.0, 5.0]), np.ones(3)
SKY, GROUND = np.array([0.30, 0.36, 0.48]), np.array([0.12, 0.09, 0.06])
TEX, SPEC, S = np.array([0.75, 0.22, 0.12]), np.full(3, 0.6), 32.0

VERTEX = """
#version 330
uniform mat4 mvp;
in vec3 position; in vec3 normal;
out vec3 p_world; out vec3 n_world;
void main() { p_world = position; n_world = normal; gl_Position = mvp * vec4(position, 1.0); }
"""
#: The course formula in GLSL, evaluated per fragment (Phong shading) or per
#: vertex (Gouraud)
COURSE = """
uniform vec3 eye, light, c, sky, ground, up, tex, spec;
uniform float s;
vec3 course(vec3 p, vec3 n) {
    vec3 N = normalize(n), V = normalize(eye - p), L = normalize(light - p);
    vec3 R = reflect(-L, N);
    vec3 ambient = mix(ground, sky, 0.5 * (dot(N, up) + 1.0));
    float diffuse_pct = max(dot(N, L), 0.0);
    float spec_pct = diffuse_pct > 0.0 ? pow(max(dot(V, R), 0.0), s) : 0.0;
    // one-sided, as the course integrator's BSDFs: nothing where the eye is below N
    return dot(N, V) > 0.0 ? tex * (ambient + c * diffuse_pct) + spec * c * spec_pct : vec3(0.0);
}
"""
FRAGMENT = "#version 330\n" + COURSE + """
in vec3 p_world; in vec3 n_world;
out vec4 colour;
void main() { colour = vec4(course(p_world, n_world), 1.0); }
"""
#: Gouraud: the formula per vertex, its colour interpolated (perspective-
#: correct, i.e. barycentrically in 3D) by the rasterizer
GOURAUD_VERTEX = "#version 330\n" + COURSE + """
uniform mat4 mvp;
in vec3 position; in vec3 normal;
out vec3 shaded;
void main() { shaded = course(position, normal); gl_Position = mvp * vec4(position, 1.0); }
"""
GOURAUD_FRAGMENT = """
#version 330
in vec3 shaded;
out vec4 colour;
void main() { colour = vec4(shaded, 1.0); }
"""


def parity(course_image, gl_image):
    """(interior pixel count, largest difference but the outliers, outliers
    above 1e-4) at the pixel centres two pixels or more inside the silhouette."""
    covered = gl_image.sum(-1) > 0  # the OpenGL clear colour is black, the course background is not
    interior = covered.copy()
    for axis in (0, 1):
        for shift in (-2, -1, 1, 2):
            interior &= np.roll(covered, shift, axis=axis)
    differences = np.abs(course_image - gl_image).max(-1)[interior]
    outliers = int((differences > 1e-4).sum())
    difference = float(np.sort(differences)[-outliers - 1]) if outliers < len(differences) else np.inf
    return len(differences), difference, outliers


def view_projection(res):
    forward = (TARGET - EYE) / np.linalg.norm(TARGET - EYE)
    right = np.cross(forward, UP)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -forward
    view[:3, 3] = -view[:3, :3] @ EYE
    f = 1 / np.tan(np.radians(FOV) / 2)  # fov along x, square image
    near, far = 0.01, 100.0
    projection = np.array([[f, 0, 0, 0], [0, f, 0, 0],
                           [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
                           [0, 0, -1, 0]])
    return projection @ view


def main():
    args = common.arguments(__doc__)
    try:
        import moderngl

        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as error:  # no moderngl, no EGL: an optional benchmark
        print(f"skipped: {type(error).__name__}: {error}")
        return
    import trimesh

    mi = mitsuba_phong.init()
    import drjit as dr

    from mitsuba_phong.rendering import render
    from mitsuba_phong.sweep import sweep

    res = 64 if args.smoke else 512
    sphere = trimesh.creation.icosphere(subdivisions=3 if args.smoke else 6)
    vertices = sphere.vertices.astype(np.float32)
    normals = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)

    # ---- OpenGL: the course shader into an RGBA32F framebuffer, read back
    vbo = ctx.buffer(np.hstack([vertices, normals]).astype("f4").tobytes())
    ibo = ctx.buffer(sphere.faces.astype("i4").tobytes())
    fbo = ctx.framebuffer(color_attachments=[ctx.texture((res, res), 4, dtype="f4")],
                          depth_attachment=ctx.depth_renderbuffer((res, res)))
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST)

    def gl_draw(vertex_shader, fragment_shader):
        """A function drawing the mesh with the course uniforms and these shaders."""
        program = ctx.program(vertex_shader=vertex_shader, fragment_shader=fragment_shader)
        for name, value in [("eye", EYE), ("light", LIGHT), ("c", C), ("sky", SKY), ("ground", GROUND),
                            ("up", UP), ("tex", TEX), ("spec", SPEC)]:
            program[name].value = tuple(float(v) for v in value)
        program["s"].value = S
        program["mvp"].write(view_projection(res).T.astype("f4").tobytes())  # column-major
        vao = ctx.vertex_array(program, [(vbo, "3f 3f", "position", "normal")], ibo)

        def frame():
            fbo.clear(0.0, 0.0, 0.0, 1.0)
            vao.render()
            return np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(res, res, 4)[::-1, :, :3]
        return frame

    gl_frame = gl_draw(VERTEX, FRAGMENT)
    gl_time = common.timed(gl_frame, args.repeats)
    gl_image = gl_frame()
    gl_gouraud = gl_draw(GOURAUD_VERTEX, GOURAUD_FRAGMENT)()

    # ---- the course integrator on the same triangles, sweep mode, 1 spp
    mesh = mi.Mesh("icosphere", len(vertices), len(sphere.faces), has_vertex_normals=True)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(vertices.ravel())
    params["vertex_normals"] = mi.Float(normals.ravel())
    params["faces"] = mi.UInt32(sphere.faces.astype(np.uint32).ravel())
    params.update()
    mesh_bsdf = mi.load_dict({"type": "course_phong", "shininess": S,
                              "diffuse_reflectance": {"type": "rgb", "value": TEX.tolist()},
                              "specular_reflectance": {"type": "rgb", "value": SPEC.tolist()}})
    mesh.set_bsdf(mesh_bsdf)
    scene_dict = {"type": "scene", "integrator": {"type": "course"},
                  "sensor": common.sensor(mi, res),
                  "environment": {"type": "hemisphere", "sky": SKY.tolist(), "ground": GROUND.tolist()},
                  "light": {"type": "point", "position": LIGHT.tolist(),
                            "intensity": {"type": "rgb", "value": C.tolist()}},
                  "icosphere": mesh}
    scene = mi.load_dict(scene_dict)
    frames = 8 if args.smoke else 32

    def course_sweep():
        for _, image in sweep(scene, "shininess", [S + k for k in range(frames)], spp=1):
            dr.eval(image)
        dr.sync_thread()

    sweep_time = common.timed(course_sweep, args.repeats)
    course_frame = {k: v / frames for k, v in sweep_time.items() if k != "runs"}
    course_image = np.array(render(scene, pixel_centers=True))
    vertex_scene = mi.load_dict({**scene_dict, "integrator": {"type": "course", "shading": "vertex"}})
    course_gouraud = np.array(render(vertex_scene, pixel_centers=True))

    # ---- parity at the pixel centres, away from the silhouette
    interior, difference, outliers = parity(course_image, gl_image)
    interior_v, difference_v, outliers_v = parity(course_gouraud, gl_gouraud)

    ratio = course_frame["median"] / gl_time["median"]
    rows = [["OpenGL (llvmpipe), draw + read back", f"{gl_time['median'] * 1e3:.2f}",
             f"{gl_time['min'] * 1e3:.2f}–{gl_time['max'] * 1e3:.2f}"],
            ["course, sweep mode, 1 spp", f"{course_frame['median'] * 1e3:.2f}",
             f"{course_frame['min'] * 1e3:.2f}–{course_frame['max'] * 1e3:.2f}"]]
    table = (f"The same {len(sphere.faces)}-triangle icosphere with the course shader, {res}² "
             f"(ms per frame, median of {args.repeats}). course / OpenGL = {ratio:.2f}. At the "
             f"{interior} interior pixel centres the images agree to {difference:.1e}, "
             f"but for {outliers} pixel(s) above 1e-4; Gouraud (`shading=\"vertex\"` against a "
             f"per-vertex shader) to {difference_v:.1e} at {interior_v}, but for {outliers_v}\n\n"
             + common.markdown_table(["renderer", "ms per frame", "spread"], rows))
    plt = common.pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(9, 3.2))
    for ax, image, title in [(axes[0], gl_image, "OpenGL"), (axes[1], course_image, "course")]:
        ax.imshow(np.clip(image, 0, 1) ** (1 / 2.2))
        ax.set_title(title)
        ax.axis("off")
    axes[2].imshow(np.abs(course_image - gl_image).max(-1), cmap="magma")
    axes[2].set_title("|difference|")
    axes[2].axis("off")
    fig.tight_layout()
    common.write_results(args, "opengl", {"resolution": res, "opengl": gl_time, "course_sweep": course_frame,
                                          "ratio": ratio, "interior_pixels": interior,
                                          "max_difference_but_outliers": difference,
                                          "outliers_above_1e-4": outliers,
                                          "gouraud": {"interior_pixels": interior_v,
                                                      "max_difference_but_outliers": difference_v,
                                                      "outliers_above_1e-4": outliers_v}}, table, fig)


if __name__ == "__main__":
    main()
