#!/usr/bin/env python3
"""Dynamic instruction mix of each bench network's measured last op (a dense layer).

What: for every `ticks <network> last-op ...` line of the golden-check firmware
(src/main.rs), the instructions of the network's last op (a dense layer) by
class: those executed in the bracketed run of all its ops less those of the
bracketed run of the ops before it (the runs between the firmware's calls to
the markers `mix_start` and `mix_end`). Classes: loads (single: LDR*, VLDR;
multi: LDRD, LDM, POP, VLDM, VPOP), stores (STR*, STM, PUSH, VSTR, VSTM,
VPUSH), DSP (SXTB16/SXTAB16 and the other SXTA/UXTA, SMLA*/SMUL*/SMUAD/SMLSD/
SMMUL, SMULL/SMLAL/UMULL/UMLAL, Q*ADD/Q*SUB, SSAT/USAT, the SIMD add/sub, SEL,
PKH), FPU (every other V* instruction), branches (B, BL, BX, BLX, CBZ, CBNZ,
TBB, TBH; a POP into pc counts as a multi load) and other integer instructions
(IT included). Conditional instructions skipped in an IT block count too, as
they do for `-icount` and so for SysTick. Each layer's count is also split by
where the instructions lie (the symbol table's function ranges): in the
runtime's `kernels` module (the dense kernel), or elsewhere (decoding the op
from the blob, the executor's dispatch and checks).

How: qemu 7.2 has no TCG plugins, so it runs the firmware (`-icount shift=0`,
as measure.sh does) with `-d in_asm,exec,nochain`: in_asm prints each
translated block's instructions once, followed by the block's first `Trace`
line whose host address names the block from then on; exec prints a `Trace`
line each time a block runs (nochain: every time). A block can stop early:
`cpu_io_recompile: rewound execution of TB to <pc>` (a SysTick read, an I/O
access under -icount, that was not the block's last instruction: only the
instructions before <pc> ran, then <pc> runs as a block of its own) and
`Stopped execution of TB chain` (the icount budget ran out: the block did not
run). The marker addresses come from the ELF's symbol table (llvm-nm). A
bracket counts the blocks after the one at `mix_start` up to, not including,
the one at `mix_end`: the run plus the SysTick reads and the moves around
them, the same in both brackets of a line, so they cancel. Check: the
difference against SysTick's, (with - before) x 40, where each count resolves
40 instructions; the difference is printed, and outside [-80, +80] the script
fails.

Usage: python3 instruction-mix.py <firmware ELF> <llvm-nm>
"""
import bisect
import collections
import re
import subprocess
import sys
import tempfile

CONDITIONS = {"eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc",
              "hi", "ls", "ge", "lt", "gt", "le", "al"}
BRANCHES = {"b", "bl", "blx", "bx", "cbz", "cbnz", "tbb", "tbh"}
DSP = ("sxtb16", "uxtb16", "sxta", "uxta", "smla", "smul", "smua", "smus",
       "smls", "smml", "smmu", "umull", "umlal", "umaal", "ssat", "usat",
       "qadd", "qsub", "qdadd", "qdsub", "qasx", "qsax", "sadd", "ssub",
       "sasx", "ssax", "shadd", "shsub", "uadd", "usub", "uasx", "usax",
       "uqadd", "uqsub", "uhadd", "uhsub", "usad", "sel", "pkh")
KERNELS = "microvalue_runtime::kernels::"
CLASSES = ("loads", "multi", "stores", "dsp", "fpu", "branch", "other")
INSN = re.compile(r"^0x([0-9a-f]+):\s+[0-9a-f]{4}(?: [0-9a-f]{4})?\s+(\S+)")
TRACE = re.compile(r"^Trace \d+: (0x[0-9a-f]+) \[[0-9a-f]+/([0-9a-f]+)/")


def classify(mnemonic):
    """The classes (a tuple: a multi load is also a load) of one instruction."""
    m = mnemonic.lower().split(".")[0]
    if m.startswith(("ldrd", "ldm", "pop", "vldm", "vpop")):
        return ("loads", "multi")
    if m.startswith(("ldr", "vldr")):
        return ("loads",)
    if m.startswith(("str", "stm", "push", "vstr", "vstm", "vpush")):
        return ("stores",)
    if m.startswith(DSP):
        return ("dsp",)
    if m.startswith("v"):
        return ("fpu",)
    if m[-2:] in CONDITIONS and m[:-2] in BRANCHES:
        m = m[:-2]
    return ("branch",) if m in BRANCHES else ("other",)


def symbol(nm_output, name):
    for line in nm_output.splitlines():
        fields = line.split()
        if len(fields) == 3 and fields[2] == name:
            return int(fields[0], 16) & ~1
    sys.exit(f"instruction-mix: no symbol {name}")


def functions(nm_output):
    """The firmware's functions as sorted (start, end, demangled name)."""
    ranges = []
    for line in nm_output.splitlines():
        fields = line.split(maxsplit=3)
        if len(fields) == 4 and fields[2] in "tT":
            start = int(fields[0], 16) & ~1
            ranges.append((start, start + int(fields[1], 16), fields[3]))
    return sorted(ranges)


def in_kernels(counts, ranges):
    """How many of the counted instructions lie in the runtime's kernels module."""
    starts = [r[0] for r in ranges]
    total = 0
    for address, n in counts.items():
        if isinstance(address, int):
            i = bisect.bisect_right(starts, address) - 1
            if i >= 0 and address < ranges[i][1] and ranges[i][2].startswith(KERNELS):
                total += n
    return total


def mixes(log, start, end):
    """The class and per-address counts of each bracket, and the blocks cut short in them."""
    blocks = {}  # host address of a block -> [(guest address, classes)]
    pending = None  # the instructions of the block printed last, not yet run
    brackets, counts, last, state, cut = [], None, [], "out", 0

    def add(insns, sign):
        counts["total"] += sign * len(insns)
        for address, classes in insns:
            counts[address] += sign
            for c in classes:
                counts[c] += sign

    for line in log:
        if line.startswith("IN:"):
            pending = []
        elif pending is not None and (match := INSN.match(line)):
            pending.append((int(match[1], 16), classify(match[2])))
        elif match := TRACE.match(line):
            if pending is not None:
                blocks[match[1]], pending = pending, None
            pc = int(match[2], 16)
            if pc == start:
                state, counts = "marker", collections.Counter()
            elif pc == end and state == "in":
                brackets.append((counts, cut))
                state, cut = "out", 0
            elif state != "out":
                state, last = "in", blocks[match[1]]
                add(last, 1)
        elif state == "in" and line.startswith("cpu_io_recompile: rewound"):
            rewound = int(line.split()[-1], 16)
            add([i for i in last if i[0] >= rewound], -1)
            last, cut = [], cut + 1
        elif state == "in" and line.startswith("Stopped execution of TB"):
            add(last, -1)
            last, cut = [], cut + 1
    return brackets


def main():
    elf, llvm_nm = sys.argv[1], sys.argv[2]
    nm = subprocess.run([llvm_nm, elf], check=True, capture_output=True, text=True)
    sized = subprocess.run([llvm_nm, "--print-size", "-C", elf], check=True,
                           capture_output=True, text=True)
    ranges = functions(sized.stdout)
    start, end = symbol(nm.stdout, "mix_start"), symbol(nm.stdout, "mix_end")
    with tempfile.TemporaryDirectory() as tmp:
        log_path = f"{tmp}/qemu.log"
        run = subprocess.run(
            ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4",
             "-display", "none", "-monitor", "none", "-serial", "null",
             "-semihosting-config", "enable=on,target=native", "-icount", "shift=0",
             "-kernel", elf, "-d", "in_asm,exec,nochain", "-D", log_path],
            capture_output=True, text=True)
        if "done" not in run.stdout.splitlines():
            sys.exit(f"instruction-mix: firmware failed:\n{run.stdout}{run.stderr}")
        with open(log_path, errors="replace") as log:
            brackets = mixes(log, start, end)
    ops = [line.split() for line in run.stdout.splitlines() if " last-op " in line]
    if 2 * len(ops) != len(brackets):
        sys.exit(f"instruction-mix: {len(ops)} last-op lines, {len(brackets)} brackets")
    bad = False
    for op, before, with_last in zip(ops, brackets[0::2], brackets[1::2]):
        counts = with_last[0].copy()
        counts.subtract(before[0])
        cut = before[1] + with_last[1]
        systick = (int(op[6]) - int(op[4])) * 40
        diff = counts["total"] - systick
        bad |= not -80 <= diff <= 80
        print(f"{op[10]:8} {op[1]:11} {counts['total']:6} instr: "
              f"loads {counts['loads']} (multi {counts['multi']}), stores {counts['stores']}, "
              f"dsp {counts['dsp']}, fpu {counts['fpu']}, branch {counts['branch']}, "
              f"other {counts['other']}; SysTick {systick} ({diff:+d}), blocks cut short {cut}")
        kernel, macs = in_kernels(counts, ranges), int(op[8])
        print(f"{'':20} in {KERNELS}* {kernel} ({kernel / macs:.2f} per multiply-accumulate), "
              f"decoding and dispatching the op {counts['total'] - kernel}")
    if bad:
        sys.exit("instruction-mix: log and SysTick disagree beyond [-80, +80]")


if __name__ == "__main__":
    main()
