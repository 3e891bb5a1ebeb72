# chainopt: the two set-up commands (see README.md).
#   make demo   install system libraries if missing, install chainopt, run the main job
#   make test   the same plus test requirements, then the C tests (plain and under ASan/UBSan),
#               the Python test suite (twice: as is, and with libm taking the code paths of a CPU
#               without AVX2 and FMA, as another machine would) and the extension under
#               valgrind memcheck
#   make valgrind   only the valgrind check (tools/valgrind_check.sh)
PYTHON ?= python3
PIP    ?= $(PYTHON) -m pip
OUT    ?= chainopt_output

.PHONY: demo test deps test-deps install install-test ctest ctest-asan pytest pytest-hwcaps clean

demo: deps install
	$(PYTHON) -m chainopt demo --out $(OUT)

test: deps test-deps install-test ctest ctest-asan pytest pytest-hwcaps valgrind

deps:
	@sh tools/install_system_deps.sh

test-deps:
	@sh tools/install_system_deps.sh --test

install:
	$(PIP) install --upgrade-strategy only-if-needed .

install-test:
	$(PIP) install --upgrade-strategy only-if-needed ".[test]" -Ccmake.define.CO_WERROR=ON

ctest:
	cmake -S . -B build/ctest -DCO_BUILD_PYEXT=OFF -DCO_BUILD_TESTS=ON -DCO_WERROR=ON \
	      -DCMAKE_BUILD_TYPE=RelWithDebInfo
	cmake --build build/ctest -j 2
	ctest --test-dir build/ctest --output-on-failure

ctest-asan:
	cmake -S . -B build/asan -DCO_BUILD_PYEXT=OFF -DCO_BUILD_TESTS=ON -DCO_WERROR=ON \
	      -DCO_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
	cmake --build build/asan -j 2
	ctest --test-dir build/asan --output-on-failure

pytest:
	$(PYTHON) -m pytest -q -p no:cacheprovider

# the suite again with glibc's libm on the code paths of another CPU (no AVX2, no FMA): a test
# pinned to this machine's bits fails here (glibc ignores the tunable on other architectures)
pytest-hwcaps:
	GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA $(PYTHON) -m pytest -q -p no:cacheprovider

# memcheck over the installed extension (make install first): 0 errors and no block lost by
# chainopt code, or it fails
.PHONY: valgrind
valgrind:
	PYTHON=$(PYTHON) sh tools/valgrind_check.sh

clean:
	rm -rf build dist $(OUT)
