# A corpus of AZee files compiled to .glb animations, rebuilding exactly what changed.
#
#   make            compile each changed file, one azeec run per file (make -j4 runs four at once)
#   make batch      compile every file in one azeec run, -j auto workers (the fastest from clean)
#   make clean      remove out/
#
# `azeec compile -MD` writes out/NAME.d beside out/NAME.glb: a Make rule listing every file
# that compile read (the .azee, each --rules and --lexicon file, an avatar, a profile), and an
# empty rule for each of them, so a deleted rules file makes its dependents rebuild instead of
# stopping make. `-include` reads them back; the first build has none, and needs none.

AZEEC ?= azeec
OUT   ?= out

SIGNS   := $(wildcard signs/*.azee)
RULES   := $(wildcard rules/*.azee)
GLBS    := $(patsubst signs/%.azee,$(OUT)/%.glb,$(SIGNS))
OPTIONS := $(foreach f,$(RULES),--rules $(f))

.PHONY: all batch clean
all: $(GLBS)

# One file's own options: only this story uses the coast lexicon.
$(OUT)/calm-lighthouse.glb: OPTIONS += --lexicon lexicon/coast.toml

$(OUT)/%.glb: signs/%.azee | $(OUT)
	$(AZEEC) compile $< -o $@ -MD -q $(OPTIONS)

# Every file in one run: one start-up for the whole corpus and a worker per core. The files
# share their options here, so the per-file lexicon is given to all of them.
batch: | $(OUT)
	$(AZEEC) compile $(SIGNS) -d $(OUT) -MD -j auto $(OPTIONS) --lexicon lexicon/coast.toml

$(OUT):
	mkdir -p $@

clean:
	rm -rf $(OUT)

-include $(GLBS:.glb=.d)
