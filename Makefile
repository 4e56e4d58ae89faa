# Two commands matter: `make demo` and `make test`. Both build .venv first.
PY_SYS ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
LINK := $(VENV)/links/hair_preview

.PHONY: demo test bench venv clean wheels

venv: $(STAMP)

$(STAMP): requirements.txt
	@command -v $(PY_SYS) >/dev/null || { echo "need $(PY_SYS)"; exit 2; }
	./.ci/system-packages
	$(PY_SYS) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	mkdir -p $(VENV)/links
	ln -sfn ../.. $(LINK)
	echo "$(abspath $(VENV)/links)" > $$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/hair_preview_dev.pth
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(PY) -m hair_preview demo-scene out/demo.blend --strands 20000 --points 16 --style wavy --seed 1
	$(PY) -m hair_preview export out/demo.blend out/demo.hair
	$(PY) -m hair_preview info out/demo.hair
	$(PY) -m hair_preview render out/demo.blend --out out/demo.exr --png out/demo.png --report out/demo.json

test: $(STAMP)
	$(PY) -m pytest -q tests

bench: $(STAMP)
	$(PY) tests/bench/bench_io.py
	$(PY) tests/bench/bench_raster.py
	$(PY) tests/bench/bench_volume.py
	$(PY) tests/bench/bench_lod.py
	$(PY) tests/bench/bench_renderer.py

clean:
	rm -rf $(VENV) out

# The wheels blender_manifest.toml bundles (Blender's Python is 3.11).
WHEEL_PLATFORMS := manylinux2014_x86_64 win_amd64 macosx_11_0_arm64
wheels: $(STAMP)
	mkdir -p wheels
	for plat in $(WHEEL_PLATFORMS); do \
	  $(PY) -m pip download --quiet --only-binary :all: --no-deps --platform $$plat \
	    --python-version 3.11 -d wheels moderngl==5.13.0 glcontext==3.1.0; done
