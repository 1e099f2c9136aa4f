"""The course integrator against an OpenGL rasterizer drawing the same mesh
with the course shader: Mesa's llvmpipe (CPU) through moderngl and a headless
EGL context, 512², one sample per pixel centre. Optional: it needs

    apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1
    .venv/bin/pip install moderngl

and says "skipped" without them. Target from the issue: course time per frame
in sweep mode / OpenGL time per frame <= 1.0. Also reports how far the two
images are apart at every pixel centre both cover, silhouettes included
(rasterizer parity), per fragment and per vertex, on the fine icosphere and
on an 80-triangle one (whose interpolated normals turn away from the eye
inside its silhouette).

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
    // every fragment is shaded, also where N turns away from the eye (silhouettes)
    return tex * (ambient + c * diffuse_pct) + spec * c * spec_pct;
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


def parity(course_image, course_covered, gl_image):
    """{covered pixels, largest difference but the outliers, outliers above
    1e-4, pixels only one renderer covers} over the pixel centres both
    renderers cover, silhouettes included."""
    gl_covered = gl_image.sum(-1) > 0  # the clear colour is black; the ambient never is
    both = course_covered & gl_covered
    differences = np.abs(course_image - gl_image).max(-1)[both]
    outliers = int((differences > 1e-4).sum())
    difference = float(np.sort(differences)[-outliers - 1]) if outliers < len(differences) else np.inf
    return {"covered_pixels": int(both.sum()), "max_difference_but_outliers": difference,
            "outliers_above_1e-4": outliers, "covered_by_one": int((course_covered != gl_covered).sum())}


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


class Icosphere:
    """An icosphere with unit vertex normals, drawn by OpenGL (``draw``: a
    function returning the frame of these shaders) and by Mitsuba (``scene``
    with the course integrator of that shading)."""

    def __init__(self, mi, ctx, res, subdivisions):
        import trimesh

        self.mi, self.ctx, self.res = mi, ctx, res
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
        self.faces = sphere.faces
        vertices = sphere.vertices.astype(np.float32)
        normals = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
        self.vbo = ctx.buffer(np.hstack([vertices, normals]).astype("f4").tobytes())
        self.ibo = ctx.buffer(sphere.faces.astype("i4").tobytes())
        self.fbo = ctx.framebuffer(color_attachments=[ctx.texture((res, res), 4, dtype="f4")],
                                   depth_attachment=ctx.depth_renderbuffer((res, res)))
        self.mesh = mi.Mesh("icosphere", len(vertices), len(sphere.faces), has_vertex_normals=True)
        params = mi.traverse(self.mesh)
        params["vertex_positions"] = mi.Float(vertices.ravel())
        params["vertex_normals"] = mi.Float(normals.ravel())
        params["faces"] = mi.UInt32(sphere.faces.astype(np.uint32).ravel())
        params.update()
        self.mesh.set_bsdf(mi.load_dict({"type": "course_phong", "shininess": S,
                                         "diffuse_reflectance": {"type": "rgb", "value": TEX.tolist()},
                                         "specular_reflectance": {"type": "rgb", "value": SPEC.tolist()}}))

    def draw(self, vertex_shader, fragment_shader):
        """A function drawing the mesh with the course uniforms and these shaders."""
        import moderngl

        ctx = self.ctx
        program = ctx.program(vertex_shader=vertex_shader, fragment_shader=fragment_shader)
        for name, value in [("eye", EYE), ("light", LIGHT), ("c", C), ("sky", SKY), ("ground", GROUND),
                            ("up", UP), ("tex", TEX), ("spec", SPEC)]:
            program[name].value = tuple(float(v) for v in value)
        program["s"].value = S
        program["mvp"].write(view_projection(self.res).T.astype("f4").tobytes())  # column-major
        vao = ctx.vertex_array(program, [(self.vbo, "3f 3f", "position", "normal")], self.ibo)

        def frame():
            self.fbo.use()
            ctx.enable(moderngl.DEPTH_TEST)
            self.fbo.clear(0.0, 0.0, 0.0, 1.0)
            vao.render()
            res = self.res
            return np.frombuffer(self.fbo.read(components=4, dtype="f4"), "f4").reshape(res, res, 4)[::-1, :, :3]
        return frame

    def scene(self, shading="pixel"):
        mi = self.mi
        return mi.load_dict({"type": "scene", "integrator": {"type": "course", "shading": shading},
                             "sensor": common.sensor(mi, self.res),
                             "environment": {"type": "hemisphere", "sky": SKY.tolist(), "ground": GROUND.tolist()},
                             "light": {"type": "point", "position": LIGHT.tolist(),
                                       "intensity": {"type": "rgb", "value": C.tolist()}},
                             "icosphere": self.mesh})

    def parities(self):
        """{"fragment": parity, "vertex": parity} of this mesh at the pixel centres."""
        from mitsuba_phong.rendering import pixel_center_rays, render

        scene = self.scene()
        rays, _ = pixel_center_rays(scene.sensors()[0])
        covered = np.array(scene.ray_intersect(rays).is_valid()).reshape(self.res, self.res)
        found = {}
        for name, shading, shaders in [("fragment", "pixel", (VERTEX, FRAGMENT)),
                                       ("vertex", "vertex", (GOURAUD_VERTEX, GOURAUD_FRAGMENT))]:
            course = np.array(render(scene if shading == "pixel" else self.scene(shading), pixel_centers=True))
            gl = self.draw(*shaders)()
            found[name] = {**parity(course, covered, gl), "images": (gl, course)}
        return found


def main():
    args = common.arguments(__doc__)
    try:
        import moderngl

        ctx = moderngl.create_standalone_context(backend="egl")
    except Exception as error:  # no moderngl, no EGL: an optional benchmark
        print(f"skipped: {type(error).__name__}: {error}")
        return
    mi = mitsuba_phong.init()
    import drjit as dr

    from mitsuba_phong.sweep import sweep

    res = 64 if args.smoke else 512
    fine, coarse = Icosphere(mi, ctx, res, 3 if args.smoke else 6), Icosphere(mi, ctx, res, 1)

    # ---- time per frame: OpenGL's draw and read-back, the course integrator's sweep at 1 spp
    gl_frame = fine.draw(VERTEX, FRAGMENT)
    gl_time = common.timed(gl_frame, args.repeats)
    scene = fine.scene()
    frames = 8 if args.smoke else 32

    def course_sweep():
        for _, image in sweep(scene, "shininess", [S + k for k in range(frames)], spp=1):
            dr.eval(image)
        dr.sync_thread()

    sweep_time = common.timed(course_sweep, args.repeats)
    course_frame = {k: v / frames for k, v in sweep_time.items() if k != "runs"}

    # ---- parity at every pixel centre both cover, per fragment and per vertex
    meshes = {"fine": fine.parities(), "coarse": coarse.parities()}
    ratio = course_frame["median"] / gl_time["median"]
    rows = [["OpenGL (llvmpipe), draw + read back", f"{gl_time['median'] * 1e3:.2f}",
             f"{gl_time['min'] * 1e3:.2f}–{gl_time['max'] * 1e3:.2f}"],
            ["course, sweep mode, 1 spp", f"{course_frame['median'] * 1e3:.2f}",
             f"{course_frame['min'] * 1e3:.2f}–{course_frame['max'] * 1e3:.2f}"]]
    parity_rows = [[f"{name} ({len(mesh.faces)} triangles)", kind, found["covered_pixels"],
                    f"{found['max_difference_but_outliers']:.1e}", found["outliers_above_1e-4"],
                    found["covered_by_one"]]
                   for name, mesh in [("fine", fine), ("coarse", coarse)] for kind, found in meshes[name].items()]
    table = (f"The same {len(fine.faces)}-triangle icosphere with the course shader, {res}² "
             f"(ms per frame, median of {args.repeats}). course / OpenGL = {ratio:.2f}.\n\n"
             + common.markdown_table(["renderer", "ms per frame", "spread"], rows)
             + "\n\nParity at every pixel centre both cover, silhouettes included (shader per fragment "
               "against `shading=\"pixel\"`, per vertex against `shading=\"vertex\"`): the largest "
               "difference but the outliers above 1e-4, and the pixels one renderer covers and the other "
               "does not (edge ties)\n\n"
             + common.markdown_table(["mesh", "shader", "pixels", "difference", "outliers", "covered by one"],
                                     parity_rows))
    plt = common.pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(9, 6.2))
    for row, name in zip(axes, ("fine", "coarse")):
        gl_image, course_image = meshes[name]["fragment"]["images"]
        for ax, image, title in [(row[0], gl_image, f"OpenGL, {name}"), (row[1], course_image, f"course, {name}")]:
            ax.imshow(np.clip(image, 0, 1) ** (1 / 2.2))
            ax.set_title(title)
            ax.axis("off")
        row[2].imshow(np.abs(course_image - gl_image).max(-1), cmap="magma")
        row[2].set_title("|difference|")
        row[2].axis("off")
    fig.tight_layout()
    parities = {name: {kind: {k: v for k, v in found.items() if k != "images"} for kind, found in mesh.items()}
                for name, mesh in meshes.items()}
    common.write_results(args, "opengl", {"resolution": res, "opengl": gl_time, "course_sweep": course_frame,
                                          "ratio": ratio, "parity": parities}, table, fig)


if __name__ == "__main__":
    main()
