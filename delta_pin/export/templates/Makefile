# Builds replay, which runs the exported controller @LABEL@ over a CSV log
# (see replay.c). Written by `delta-pin export`.
CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -Werror -pedantic -O2

replay: replay.c @LABEL@.c @LABEL@.h dp_controllers.c dp_controllers.h
	$(CC) $(CFLAGS) -o replay replay.c @LABEL@.c dp_controllers.c -lm

clean:
	rm -f replay

.PHONY: clean
