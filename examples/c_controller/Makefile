# Build the replay example: make          (double, the simulated controller bit for bit)
#                            make FLOAT=1  (single precision, as on a Cortex-M4F)
# One line without make:
#   cc -std=c99 -O2 -ffp-contract=off -I../../fmus/ftadrc_controller main.c ../../fmus/ftadrc_controller/ftadrc.c -lm -o ftadrc_replay
CC ?= cc
OUT ?= ftadrc_replay
SRC_DIR = ../../fmus/ftadrc_controller
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic -ffp-contract=off
ifeq ($(FLOAT),1)
CFLAGS += -DFTADRC_FLOAT
endif

$(OUT): main.c $(SRC_DIR)/ftadrc.c $(SRC_DIR)/ftadrc.h
	$(CC) $(CFLAGS) -I$(SRC_DIR) main.c $(SRC_DIR)/ftadrc.c -lm -o $@

run: $(OUT)
	./$(OUT) sensors.csv

clean:
	rm -f $(OUT)

.PHONY: run clean
