# A C closed loop against rpfc's static library (see docs/guide.md, "C").
#
# From the repository root:
#   cargo build --release -p rpfc-ffi     # target/release/librpfc_ffi.a
#   make -C examples/c                    # examples/c/closed_loop
#   ./examples/c/closed_loop
#
# In your own build: add the header's directory to the include path, link the static
# library and the system libraries Rust's standard library needs (the list
# `cargo rustc --release -p rpfc-ffi --crate-type staticlib -- --print native-static-libs`
# prints for your platform; this one is Linux's).

RPFC_ROOT ?= ../..
RPFC_INCLUDE ?= $(RPFC_ROOT)/crates/rpfc-ffi/include
RPFC_LIB ?= $(RPFC_ROOT)/target/release/librpfc_ffi.a

CC ?= cc
# -ffp-contract=off: no fused multiply-add in the plant, so that the commands equal the
# Rust loop's bit for bit (crates/rpfc-ffi/tests/c_api.rs)
CFLAGS ?= -std=c11 -O2 -Wall -Wextra -ffp-contract=off
CPPFLAGS += -I$(RPFC_INCLUDE)
LDLIBS += -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc

closed_loop: closed_loop.c plant.c plant.h $(RPFC_INCLUDE)/rpfc.h $(RPFC_LIB)
	$(CC) $(CPPFLAGS) $(CFLAGS) closed_loop.c plant.c $(RPFC_LIB) $(LDFLAGS) $(LDLIBS) -o $@

$(RPFC_LIB):
	@echo "$(RPFC_LIB) is missing: run 'cargo build --release -p rpfc-ffi' first" >&2
	@exit 1

clean:
	rm -f closed_loop

.PHONY: clean
