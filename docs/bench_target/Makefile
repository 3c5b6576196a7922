# The bench target's reference implementation: make, then
#   ./example_target 127.0.0.1:47210 127.0.0.1:47211
CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -Werror -pedantic -O2

all: example_target test_vectors

example_target: example_target.c edob_bench.c edob_bench.h
	$(CC) $(CFLAGS) -o $@ example_target.c edob_bench.c

test_vectors: test_vectors.c edob_bench.c edob_bench.h
	$(CC) $(CFLAGS) -o $@ test_vectors.c edob_bench.c

clean:
	rm -f example_target test_vectors

.PHONY: all clean
