# Two commands do all the set-up on a fresh Debian machine:
#   make demo   virtual environment, install, LLVM check, render scenes/sphere.xml to out/
#   make test   the same set-up, then the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# tests whose float32 results depend on the instruction set
CPU_SENSITIVE := tests/test_stability.py tests/test_course.py tests/test_course_phong.py \
                 tests/test_hemisphere.py tests/test_validate.py

.PHONY: demo test lint lowest gl docs setup llvm browser clean

demo: setup
	mkdir -p out
	$(BIN)/mitsuba-phong render scenes/sphere.xml -o out/sphere.exr

# The hard cases run again as code for an AVX2 CPU where this one has AVX-512
# (float32 results differ between instruction sets; see llvm.TARGETS). Both
# runs always run; the target fails if either does.
test: setup browser
	@status=0; $(BIN)/python -m pytest || status=1; \
	if grep -qw avx512f /proc/cpuinfo; then \
	    echo "the CPU-sensitive tests again, as code for an AVX2 CPU:"; \
	    MITSUBA_PHONG_LLVM_TARGET=avx2 $(BIN)/python -m pytest $(CPU_SENSITIVE) || status=1; fi; \
	exit $$status

# The optional OpenGL comparison (benchmarks/opengl.py, its smoke test):
# Mesa's EGL (llvmpipe, on the CPU) and moderngl
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1
gl: setup
	@$(BIN)/python -c "import moderngl; moderngl.create_standalone_context(backend='egl')" \
	    2>/dev/null || { sh scripts/apt-install.sh "$(GL_PACKAGES)" \
	    "the OpenGL comparison needs Mesa's EGL" && $(BIN)/pip install --quiet -e '.[gl]'; }

lint: setup
	$(BIN)/ruff check .

# The lowest versions pyproject.toml declares, laid over the venv's: the tests
# of what those packages do for the lab (meshes, images, the command line)
LOWEST := numpy==2.0.0 trimesh==5.0.0 matplotlib==3.9.0 tqdm==4.70.0 OpenEXR==3.5.0
lowest: setup
	rm -rf $(VENV)/lowest
	$(BIN)/pip install --quiet --no-deps --target $(VENV)/lowest $(LOWEST)
	PYTHONPATH=$(VENV)/lowest $(BIN)/python -m pytest -p no:cacheprovider \
	    tests/test_meshes.py tests/test_scenes.py tests/test_cli.py tests/test_display.py

# The figures of the README and docs/ from the current code, the energy and
# ambient-occlusion tables and plots, and the generated pages (plugins.md
# from the plugins' docstrings, performance.md from benchmarks/results/;
# about a minute)
docs: setup
	$(BIN)/mitsuba-phong gallery out/docs/gallery > /dev/null
	cp out/docs/gallery/gallery.png docs/gallery.png
	$(BIN)/mitsuba-phong accuracy sphere -D res=128 -o out/docs > /dev/null
	cp out/docs/sphere_accuracy.png docs/accuracy.png
	$(BIN)/python examples/inverse_rendering.py --out docs > /dev/null
	$(BIN)/python docs/energy.py > /dev/null
	$(BIN)/python docs/ambient_occlusion.py > /dev/null
	$(BIN)/python docs/build.py > /dev/null

setup: $(VENV)/.installed llvm

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV) || { sh scripts/apt-install.sh python3-venv \
	    "Python's venv module is missing" && $(PYTHON) -m venv --clear $(VENV); }
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

# drjit needs a libLLVM it can use (Debian 12's 14 and 15 crash mid-render)
llvm: $(VENV)/.installed
	@$(BIN)/mitsuba-phong llvm >/dev/null 2>&1 || sh scripts/apt-install.sh libllvm19 \
	    "drjit needs LLVM 19 (Debian 12's LLVM 14/15 abort renders; or set DRJIT_LIBLLVM_PATH)"
	@printf 'libLLVM: '; $(BIN)/mitsuba-phong llvm

# the viewer's browser tests drive Debian's chromium (Playwright's own
# download needs the network); without it they skip with a message
browser:
	@test -x /usr/bin/chromium || sh scripts/apt-install.sh chromium \
	    "the viewer's browser tests need chromium" || true

clean:
	rm -rf out .pytest_cache
