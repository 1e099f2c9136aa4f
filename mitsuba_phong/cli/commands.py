"""The commands, one class each: its name and help, its arguments, and
``run(args)``. :data:`COMMANDS` is what the parser is assembled from; a new
command is a class here and its entry in that table.

Nothing here imports mitsuba or drjit before a command runs: signals are
handled from the first line of ``main``, also while they load."""

from __future__ import annotations

import argparse
import contextlib
import os

from mitsuba_phong import interrupts

from . import outputs
from .errors import CLIError, plugin_errors
from .options import (
    check_sampling,
    defines_of,
    display_options,
    lab_options,
    sample_count,
    sampling_options,
    scene_options,
)
from .outputs import RUN, note, show

# ---------------------------------------------------------------- set-up shared by the commands

def init_lab(args):
    """mitsuba_phong.init(--variant), then the --models files: their errors
    (also an installed package's broken model entry point) as one-line
    CLIErrors. Returns the mitsuba module."""
    import mitsuba_phong
    from mitsuba_phong.llvm import LLVMError

    try:
        mi = mitsuba_phong.init(args.variant)  # first: mitsuba loads only once the libLLVM is checked
        from mitsuba_phong.models import import_models

        for source in args.models:
            import_models(source)
        interrupts.check()
        return mi
    except LLVMError as error:  # one line already; mitsuba must not load (its drjit would print)
        raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None
    except (RuntimeError, ValueError, ImportError) as error:
        from mitsuba_phong.validate import one_line

        raise CLIError(one_line(str(error).removeprefix("mitsuba_phong: "))) from None
    except TypeError as error:  # an installed package's model (a --models file's is an ImportError)
        if not str(error).startswith("register_model:"):
            raise
        from mitsuba_phong.validate import one_line

        raise CLIError(f"a model entry point (group mitsuba_phong.models) was refused: "
                       f"{one_line(str(error))}") from None


def scene_path(args) -> str:
    """The file SCENE names (a path, or a bundled scene's), before anything loads."""
    from mitsuba_phong import bundled

    try:
        return bundled.resolve(args.scene)
    except ValueError as error:
        raise CLIError(str(error)) from None


def scene_file(args):
    """The checked scene file of SCENE, -D and --model (the lab set up first)."""
    from mitsuba_phong.scene import SceneFile

    defines = defines_of(args)
    init_lab(args)  # first: it refuses a libLLVM that would abort; --models before --model
    with plugin_errors():
        scene = SceneFile(args.scene, defines, model=args.model, sampler=getattr(args, "sampler", None))
    interrupts.check()
    return scene


def load(args):
    """(scene file, loaded scene) of SCENE: checked, repaired (and said so)."""
    scene = scene_file(args)
    with plugin_errors():
        loaded = scene.load()
    interrupts.check()
    for mesh, count in scene.repaired.items():
        note(f"mesh '{mesh}': replaced {count} zero or NaN vertex normals by their faces' normal")
    for text in scene.notes:
        note(f"note: {text}")
    return scene, loaded


# ---------------------------------------------------------------- the commands

class Command:
    """A command: ``name``, ``help``, the option groups it takes
    (``parents``), its own :meth:`arguments` and :meth:`run`."""

    name = help = ""
    parents = ()

    def arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add the command's own arguments."""

    def run(self, args) -> int | None:
        """Do the command; its exit status where it is not 0 (None: 0)."""
        raise NotImplementedError


class Render(Command):
    name, help = "render", "render a Mitsuba XML scene to EXR and a PNG preview"
    #: The exit status of a --target-error render the lab cannot vouch for.
    CANNOT_VOUCH = 3
    parents = (scene_options, sampling_options, lab_options, display_options)

    def arguments(self, parser):
        parser.add_argument("-o", "--output", help="output EXR (default: SCENE.exr beside the scene "
                                                   "file; a bundled scene's in the working folder)")
        parser.add_argument("--pixel-centers", action="store_true",
                            help="one sample at each pixel centre, box filter (rasterizer parity)")
        parser.add_argument("--target-error", type=float, metavar="E",
                            help="render until the lab vouches that the image's RMS error (pixels and colour "
                                 "channels, linear units) is at most E, e.g. 0.01 (a 95%% bound from 8 batches, "
                                 "at least 32 spp, no estimate resting on a few samples far above their pixel's "
                                 "mean); else it says why and exits with status 3, the image written")
        parser.add_argument("--adaptive", action="store_true",
                            help="with --target-error: spend the samples per pixel where the error is (box "
                                 "filters, RGB films); on the scenes measured it took more time than a uniform "
                                 "render (benchmarks/target_error.py, the guide)")

    def run(self, args):
        check_sampling(args)
        if args.adaptive and args.target_error is None:
            raise CLIError("--adaptive chooses where the samples of a --target-error render go: give "
                           "--target-error E with it")
        if args.target_error is not None:
            if args.spp is not None or args.pixel_centers:
                raise CLIError("--target-error chooses the samples itself: give it without --spp "
                               "and --pixel-centers")
            from mitsuba_phong.error import check_target

            try:
                check_target(args.target_error, "--target-error")
            except ValueError as error:
                raise CLIError(str(error)) from None
        output = args.output or outputs.default_output(scene_path(args))
        outputs.check_output(output)
        scene, loaded = load(args)  # first: mitsuba loads only once the libLLVM is checked
        from mitsuba_phong import io, rendering

        outputs.check_not_inputs(outputs.outputs_of(output), scene.inputs)
        outputs.make_folder(os.path.dirname(output))
        RUN.outputs = outputs.Outputs([output], "image")
        pixel_format = "rgb"  # of --pixel-centers renders
        with plugin_errors():  # a film the EXR writer cannot name: refused before the render
            if not args.pixel_centers and loaded.sensors():
                pixel_format = io.pixel_format(loaded.sensors()[0].film())
        note(f"rendering {scene.name}")
        with plugin_errors():
            estimate = None
            if args.target_error is not None:
                estimate = rendering.render_to_error(loaded, args.target_error, seed=args.seed, progress=True,
                                                     adaptive=args.adaptive)
                note(str(estimate))
                image = estimate.image
            else:
                image = rendering.render(loaded, spp=sample_count(args, loaded),
                                         pixel_centers=args.pixel_centers, seed=args.seed, progress=True)
        aovs = [] if args.pixel_centers else loaded.integrator().aov_names()
        outputs.write_render(image, output, aovs, pixel_format, display=args.display)
        if estimate is not None and not estimate.vouched:
            return self.CANNOT_VOUCH  # the image is written; the line above said why
        return 0


class Sweep(Command):
    name, help = "sweep", "render one scene for several values of a parameter, one EXR and PNG each " \
                          "and a contact sheet"
    parents = (scene_options, sampling_options, lab_options, display_options)

    def arguments(self, parser):
        parser.add_argument("--param", required=True,
                            help="traverse key, or a name that ends keys (shininess: every BSDF's)")
        parser.add_argument("--values", required=True,
                            help="comma-separated numbers, e.g. 1,4,16,64, or vectors: '0 4 5,2 4 5' "
                                 "(values that start with '-': --values=-1,2)")
        parser.add_argument("-o", "--output", default=".", help="output folder (default: the working folder)")

    def run(self, args):
        check_sampling(args)
        outputs.check_folder(os.path.abspath(args.output))
        try:  # "1,4,16" or vectors "0 4 5,1 4 5"
            values = [[float(x) for x in v.split()] for v in args.values.split(",")]
        except ValueError:
            raise CLIError(f"--values expects comma-separated numbers (or space-separated vectors), "
                           f"got '{args.values}'") from None
        values = [v[0] if len(v) == 1 else v for v in values]
        names = [" ".join(f"{x:.10g}" for x in (v if isinstance(v, list) else [v])) for v in values]
        if len(set(names)) != len(names) or not all(names):
            raise CLIError(f"--values must be distinct and non-empty, got '{args.values}'")
        scene, loaded = load(args)
        from mitsuba_phong import io
        from mitsuba_phong.sweep import sweep

        stem = os.path.join(args.output, f"{os.path.splitext(os.path.basename(scene.path))[0]}_{args.param}")
        exrs = [f"{stem}_{name.replace(' ', '_')}.exr" for name in names]
        sheet = f"{stem}_sheet.png"
        outputs.check_names([*(path for exr in exrs for path in outputs.outputs_of(exr)), sheet])
        outputs.check_not_inputs([*(path for exr in exrs for path in outputs.outputs_of(exr)), sheet],
                                 scene.inputs)
        with plugin_errors():
            pixel_format = io.pixel_format(loaded.sensors()[0].film())
            frames = sweep(loaded, args.param, values, spp=sample_count(args, loaded), seed=args.seed,
                           progress=True)
        outputs.check_room(args.output, exrs, loaded.sensors()[0].film())
        outputs.make_folder(args.output)  # once every value has passed the gate
        RUN.outputs = outputs.Outputs(exrs, "frames", sheet)
        shown = set(io.sheet_choice(len(exrs)))  # a long sweep keeps a few small previews
        previews = []
        with plugin_errors():
            # closing: on an error or a signal, the scene's values come back and
            # the progress bar ends its line before the message
            with contextlib.closing(frames):
                # frames first: zip then asks the sweep for one more, which ends
                # it there (its progress at n/n, the scene's values back)
                for k, ((_, image), exr) in enumerate(zip(frames, exrs)):
                    outputs.write_render(image, exr, (), pixel_format, display=args.display)
                    if k in shown:
                        previews.append((io.for_sheet(image), f"{args.param} = {names[k]}"))
        outputs.write(lambda *a: io.contact_sheet(*a, display=args.display), [p for p, _ in previews], sheet,
                      [label for _, label in previews])
        show(sheet)


class Gallery(Command):
    name, help = "gallery", "render the lecture's figures into a folder, with a labelled contact " \
                            "sheet gallery.png"
    parents = (lab_options, display_options)

    def arguments(self, parser):
        parser.add_argument("output", help="output folder")
        parser.add_argument("--res", type=int, default=256, help="image size in pixels (default: 256)")
        parser.add_argument("--spp", type=int, default=16, help="samples per pixel (default: 16)")

    def run(self, args):
        outputs.check_folder(os.path.abspath(args.output))
        if args.res < 1 or args.spp < 1:
            raise CLIError(f"--res and --spp must be positive integers, got {args.res} and {args.spp}")
        init_lab(args)
        from mitsuba_phong import io, memory
        from mitsuba_phong.gallery import figures, gallery, inputs

        with plugin_errors():  # a size no render could take: refused before the folder is made
            memory.check_memory(args.res, args.res, block_channels=5, image_channels=3, images=1,
                                lanes=args.res * args.res * args.spp)
        exrs = [os.path.join(args.output, f"{stem}.exr") for _, stem, _ in figures(args.res)]
        sheet = os.path.join(args.output, "gallery.png")
        outputs.check_not_inputs([*exrs, *map(io.preview_path, exrs), sheet], inputs())
        outputs.make_folder(args.output)
        RUN.outputs = outputs.Outputs(exrs, "figures", sheet)
        with plugin_errors():
            outputs.write(lambda *_: gallery(args.output, args.res, args.spp, display=args.display), None,
                          args.output)


class Scenes(Command):
    name, help = "scenes", "list the bundled scenes, which SCENE may name"

    def run(self, args):
        from mitsuba_phong import bundled
        from mitsuba_phong.models.describe import table

        rows = [(name, bundled.describe(name)) for name in bundled.names()]
        for line in table(rows, indent=""):
            show(line)
        show(f"(in {bundled.SCENES}; e.g. mitsuba-phong render sphere)")


class Models(Command):
    name, help = "models", "list the registered shading models (built-in, installed packages', " \
                           "--models files'): parameters, defaults, bounds, options, components, claims"
    parents = (lab_options,)

    def run(self, args):
        from mitsuba_phong.models.describe import listing

        init_lab(args)  # registers the installed packages' and the --models files' models too
        show(listing().rstrip("\n"))


class Accuracy(Command):
    name, help = "accuracy", "measure render time against RMS error for the knobs the scene calls for " \
                             "(samplers × samples, pixel centres, ambient rays, the highlight's precision): " \
                             "a chart, a markdown table and JSON"
    parents = (scene_options, lab_options)

    def arguments(self, parser):
        parser.add_argument("-o", "--output", default=".", help="output folder (default: the working folder); "
                                                               "writes SCENE_accuracy.png, .md and .json")
        parser.add_argument("--max-spp", type=int, default=64,
                            help="the most samples per pixel measured (powers of two from 1; default: 64)")
        parser.add_argument("--seeds", type=int, default=3, help="renders an error is averaged over (default: 3)")
        parser.add_argument("--repeats", type=int, default=3, help="timed renders a setting (default: 3)")
        parser.add_argument("--reference-spp", type=int, default=4096,
                            help="samples per pixel of the converged reference (default: 4096)")

    def run(self, args):
        for option in ("max_spp", "seeds", "repeats", "reference_spp"):
            if getattr(args, option) < 1:
                raise CLIError(f"--{option.replace('_', '-')} must be a positive integer, got "
                               f"{getattr(args, option)}")
        outputs.check_folder(os.path.abspath(args.output))
        scene = scene_file(args)  # checked once here, with its errors as one line
        from mitsuba_phong import accuracy, io

        stem = f"{os.path.splitext(os.path.basename(scene.path))[0]}_accuracy"
        paths = [os.path.join(args.output, f"{stem}.{ext}") for ext in ("png", "json", "md")]
        outputs.check_not_inputs(paths, scene.inputs)
        counts = [1 << k for k in range(args.max_spp.bit_length()) if 1 << k <= args.max_spp]
        with plugin_errors():
            study = accuracy.Study(args.scene, defines_of(args), args.model, counts=counts, seeds=args.seeds,
                                   repeats=args.repeats, reference_spp=args.reference_spp,
                                   progress=lambda what: note(f"measuring {what}"))
            points = study.run()
        markdown, data, figure = accuracy.report(study, points)
        for line in accuracy.summary(points):
            show(line)
        outputs.make_folder(args.output)
        outputs.write(lambda *_: io.write_report(args.output, stem, markdown, data, figure), None, paths[0])


class LLVM(Command):
    name, help = "llvm", "print the libLLVM drjit will use, or what to install"

    def run(self, args):
        from mitsuba_phong.llvm import LLVMError, configure, find_libllvm

        try:  # none configured: find_libllvm() says what it found and what to install
            show(configure() or find_libllvm())
        except LLVMError as error:
            raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None


class View(Command):
    name, help = "view", "show a scene live in the browser: its parameters as controls, switches, " \
                         "term views, a split view, save"
    parents = (scene_options, lab_options, display_options)

    def arguments(self, parser):
        parser.add_argument("--port", type=int, default=8000, help="port to listen on (0: a free one; "
                                                                   "default: 8000)")
        parser.add_argument("--host", default="127.0.0.1",
                            help="address to listen on (default: 127.0.0.1, this machine only)")
        parser.add_argument("--no-browser", action="store_true", help="print the URL without opening a browser")
        parser.add_argument("-o", "--output", default=".",
                            help="folder that Save writes into (default: the working folder)")

    def run(self, args):
        import asyncio
        import importlib.util

        if importlib.util.find_spec("aiohttp") is None:
            raise CLIError("the viewer needs aiohttp: pip install aiohttp (in a clone of the "
                           "repository: .venv/bin/pip install -e '.[view]')")
        if not 0 <= args.port < 65536:
            raise CLIError(f"--port must be from 0 (a free port) to 65535, got {args.port}")
        if not args.host.strip():
            raise CLIError("--host must be an address or a name (127.0.0.1, ::1, localhost; 0.0.0.0 or :: "
                           "for every address), got an empty one, which would mean every address")
        outputs.check_folder(os.path.abspath(args.output))
        scene = scene_file(args)
        from mitsuba_phong.viewer.server import Viewer, open_browser, serve
        from mitsuba_phong.viewer.session import Session

        with plugin_errors():  # the session loads and checks the scene
            session = Session(scene, args.display, args.output)
        interrupts.check()
        outputs.make_folder(args.output)
        RUN.outputs = outputs.Saves(session)

        def ready(url):
            show(url)
            if not args.no_browser:
                open_browser(url)  # its file, with the token, goes with the process (viewer.browser)

        try:
            asyncio.run(serve(Viewer(session, args.host), args.port, ready))
        except OSError as error:
            raise CLIError(f"cannot listen on {args.host}:{args.port}: {error.strerror or error}") from None


class Check(Command):
    name, help = "check", "hold a file's shading models to their claims (mitsuba_phong.testing.check_model): " \
                          "each check, its budget and its verdict; exit status 1 if one fails"
    parents = (lab_options,)

    def arguments(self, parser):
        parser.add_argument("file", metavar="FILE.py", help="a Python file (or module) that registers models")
        parser.add_argument("model", nargs="?", help="the model to check (default: every one the file registers)")
        parser.add_argument("--full", action="store_true", help="every option combination, more settings")

    def run(self, args):
        init_lab(args)
        from mitsuba_phong.testing.harness import check_file
        from mitsuba_phong.validate import one_line

        try:
            check_file(args.file, args.model, "full" if args.full else "quick", show)
        except (AssertionError, ImportError, ValueError) as error:
            raise CLIError(one_line(str(error))) from None


#: The commands by name, in the order --help lists them.
COMMANDS = {command.name: command for command in (Render(), Sweep(), Accuracy(), Gallery(), Scenes(), Models(),
                                                  Check(), LLVM(), View())}
