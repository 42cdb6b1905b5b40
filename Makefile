# The few verbs people type. Every target sets itself up first (a virtualenv in .venv,
# the CPU build of torch 2.13.0 first, then the package with its test extras, then the
# native GRU kernels compiled for this CPU: about 10 s, cached under ~/.cache/ifl_hybrid).

VENV    ?= .venv
PY      := $(VENV)/bin/python
PIP     := $(PY) -m pip
STAMP   := $(VENV)/.ifl_hybrid-installed
DEMO    ?= demo-output
export FLWR_DISABLE_RUNTIME_DEPENDENCY_INSTALLATION := 1
export FLWR_TELEMETRY_ENABLED := 0
export MPLBACKEND := Agg

.PHONY: setup demo test test-fast test-avx2 check bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e '.[test]'
	$(PY) -m ifl_hybrid.native
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m ifl_hybrid.demo --out $(DEMO)

test: $(STAMP)
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# The suite as an AVX2-only CPU (AMD EPYC) runs it, on an AVX-512 machine: OpenBLAS's Haswell kernels,
# numpy's and torch's AVX2 paths, MKL and oneDNN capped at AVX2, the native kernels built for x86-64-v3
# (their own cache entry). It reproduces an AVX2 machine's float rounding (e.g. the as-built URDF's bytes).
AVX2_ENV := OPENBLAS_CORETYPE=Haswell NPY_DISABLE_CPU_FEATURES=X86_V4 ATEN_CPU_CAPABILITY=avx2 \
	MKL_ENABLE_INSTRUCTIONS=AVX2 DNNL_MAX_CPU_ISA=AVX2 IFL_HYBRID_NATIVE_ARCH=x86-64-v3
test-avx2: $(STAMP)
	$(AVX2_ENV) $(PY) -m pytest -q

check: $(STAMP)
	$(VENV)/bin/ruff check ifl_hybrid tests benchmarks studies
	$(VENV)/bin/mypy ifl_hybrid tests benchmarks
	$(VENV)/bin/lint-imports

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(DEMO) .pytest_cache .mypy_cache .ruff_cache
