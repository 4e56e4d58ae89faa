# Two commands matter: `make demo` and `make test`. Both build .venv first.
PY_SYS ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
LINK := $(VENV)/links/hair_preview

.PHONY: demo test bench venv clean wheels extension blender-chroot blender-3.4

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

# The suite's other legs: the newest Blender (bpy 5.3.1, Python 3.13, numpy 2) and the oldest
# the manifest claims (bpy 4.2.13 LTS, Python 3.11), each in .venvs/<leg> from
# requirements-<leg>.txt; a leg whose Python does not run is skipped, saying so. The real
# Blender's tests run once, in the first leg (they do not depend on the module's version).
ifndef PY313
PY313 := $(firstword $(foreach p,python3.13 $(wildcard $(or $(PYENV_ROOT),$(HOME)/.pyenv)/versions/3.13*/bin/python3.13),\
  $(shell $(p) -c 'print("$(p)")' 2>/dev/null)))
endif
LEG_PY_bpy-5.3 = $(PY313)
LEG_PY_bpy-4.2 = $(PY_SYS)

.venvs/%/.installed: requirements-%.txt | $(STAMP)
	rm -rf .venvs/$*
	$(LEG_PY_$*) -m venv .venvs/$*
	.venvs/$*/bin/python -m pip install --quiet --upgrade pip
	.venvs/$*/bin/python -m pip install --quiet -r $<
	mkdir -p .venvs/$*/links
	ln -sfn ../../.. .venvs/$*/links/hair_preview
	echo "$(abspath .venvs/$*/links)" > $$(.venvs/$*/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/hair_preview_dev.pth
	touch $@

# The 4.2 leg runs on the main leg's Python and numpy, so the tests that reach no Blender (marked
# blender_free; tests/test_layering.py checks the mark) would only repeat the main leg's there.
LEG_ARGS_bpy-4.2 = -m "not blender_free"
leg = if [ -n "$(LEG_PY_$(1))" ] && $(LEG_PY_$(1)) -c '' 2>/dev/null; then \
	  $(MAKE) --no-print-directory .venvs/$(1)/.installed && \
	  .venvs/$(1)/bin/python -m pytest -q tests --ignore=tests/test_real_blender.py --ignore=tests/test_real_window.py $(LEG_ARGS_$(1)); \
	else echo "skipping the $(1) leg: $(or $(LEG_PY_$(1)),python3.13) does not run here"; fi

test: $(STAMP) extension blender-chroot blender-3.4
	$(PY) -m pytest -q tests
	@$(call leg,bpy-5.3)
	@$(call leg,bpy-4.2)

# Real Blenders for tests/test_real_blender.py and test_real_window.py: 4.3.2 on Python 3.13
# (Debian trixie chroot; CHROOT moves it) and 5.2.2 LTS on Python 3.14 (Debian unstable;
# CHROOT_SID), built outside the tree and reused while complete.
blender-chroot:
	tools/blender-chroot
	tools/blender-chroot --suite sid

# Debian's Blender 3.4.1 with Xvfb and xwd on this machine, for tests/test_real_window.py (the
# legacy add-on in a real window); installed when missing (180 packages, 178 MB down, 627 MiB
# on disk: 36 s here).
blender-3.4:
	tools/blender-window install

bench: $(STAMP)
	$(PY) tests/bench/book.py

clean:
	rm -rf $(VENV) .venvs out dist

# The wheels blender_manifest.toml bundles, unmodified from PyPI: cp311 (Blender 4.2-5.0), cp313
# (5.1+ as blender.org builds it) and cp314 (5.2+ as distributions build it on their own Python)
# per platform. flip-evaluator (regress and report's FLIP) has no cp314 wheel: numpy's FLIP runs
# there. macOS x64 has no moderngl 5.13 wheel (5.12.0 there), no flip-evaluator 1.7 (1.6.0.1) and
# no moderngl wheel for cp314 at all, so its zip covers Python 3.11 and 3.13 only.
BUNDLE := moderngl==5.13.0 glcontext==3.1.0 OpenEXR==3.5.3
BUNDLE_FLIP := flip-evaluator==1.7
BUNDLE_MACOS_X64 := moderngl==5.12.0 glcontext==3.0.0 OpenEXR==3.5.3 flip-evaluator==1.6.0.1
WHEELS := wheels/.fetched
fetch = $(PY) -m pip download --quiet --only-binary :all: --no-deps -d wheels \
  $(foreach p,$(1),--platform $(p)) --python-version $$py $(2)
BLENDER_EXT := $(VENV)/lib/python3.11/site-packages/bpy/5.0/scripts/addons_core/bl_pkg/cli/blender_ext.py

wheels: $(WHEELS)

$(WHEELS): blender_manifest.toml | $(STAMP)
	rm -rf wheels && mkdir -p wheels
	for py in 3.11 3.13 3.14; do \
	  flip=$$([ $$py = 3.14 ] || echo "$(BUNDLE_FLIP)"); \
	  $(call fetch,manylinux_2_28_x86_64 manylinux2014_x86_64,$(BUNDLE) $$flip) && \
	  $(call fetch,win_amd64,$(BUNDLE) $$flip) && \
	  $(call fetch,macosx_11_0_arm64,$(BUNDLE) $$flip) || exit 1; done
	for py in 3.11 3.13; do $(call fetch,macosx_11_0_x86_64,$(BUNDLE_MACOS_X64)) || exit 1; done
	touch $@

# dist/hair_preview-<version>-<platform>.zip, one per manifest platform, each with only
# that platform's wheels; checked by Blender's own extension tool before and after.
extension: $(WHEELS)
	mkdir -p dist && rm -f dist/hair_preview-*.zip
	$(PY) $(BLENDER_EXT) validate .
	$(PY) $(BLENDER_EXT) build --source-dir . --output-dir dist --split-platforms
	for zip in dist/hair_preview-*.zip; do $(PY) $(BLENDER_EXT) validate $$zip || exit 1; done
