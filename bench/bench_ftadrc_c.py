"""The controller in C (fmus/ftadrc_controller/ftadrc.c): time per sample on this machine, the
float build's deviation from double, and the cost on a Cortex-M4 estimated from its instruction
count.

    python bench/bench_ftadrc_c.py [--stop-time 30] [--fmu-dir build/fmus]

1. Records the paper scenario (`examples/c_controller/record.toml`, both cases, `--stop-time` s,
   the Python controller) as sensor data: what the controller saw at each 1 ms sample and the
   duties it computed.
2. Host: `bench/ftadrc_c_timing.c` replays it through the double and the float build
   (cc -O2 -ffp-contract=off): best of 5 nanoseconds per `ftadrc_sample`, and the largest and
   RMS difference of the duties from the recorded (simulated, double) ones: 0 for double, the
   float build's deviation for float (the same inputs each sample: the deviation of the
   computation, not of a closed loop).
3. Cortex-M4 (if `arm-none-eabi-gcc` and `qemu-system-arm` are installed; Debian packages
   gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm): the first 300 samples of the
   FTADRC recording through the controller built for Cortex-M4 with its single-precision FPU
   (`-DFTADRC_FLOAT -mfpu=fpv4-sp-d16 -mfloat-abi=hard`) and with doubles in software, both
   algorithms, run on QEMU's mps2-an386 with one instruction per translation block and the
   executed instructions traced. Per sample: instructions executed (exact, from the trace) and
   a cycle estimate from them with the Cortex-M4's instruction timings (Cortex-M4 TRM, chapter
   3 "Instruction timing", and the FPU chapter): 1 cycle for ALU and single-precision
   add/multiply/compare/move, 2 for a load or store (LDRD/STRD 3), 1 + n for push/pop/LDM/STM
   and VPUSH/VPOP of n registers, 3 for a taken branch (1 + pipeline refill) and 1 for one
   not taken, 14 for VDIV.F32/VSQRT.F32, 12 for SDIV/UDIV (their worst case), 3 for VMLA/VFMA.
   No wait states (code in zero-wait RAM or flash accelerator). Against the paper's budget:
   1 ms at 72 MHz = 72000 cycles.
"""
from __future__ import annotations

import argparse
import csv
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CTL = ROOT / "fmus" / "ftadrc_controller"
HERE = Path(__file__).resolve().parent
M4 = HERE / "cortex_m4"
M4_SAMPLES = 300
BUDGET_CYCLES = 72_000            # 1 ms at 72 MHz (the paper's STM32)
CLOCK_HZ = 72e6


def record(stop_time: float, case: str, out: Path, fmu_dir) -> None:
    cmd = [sys.executable, str(ROOT / "examples" / "c_controller" / "record_sensors.py"),
           "--stop-time", str(stop_time), "--case", case, "--out", str(out)]
    if fmu_dir:
        cmd += ["--fmu-dir", str(fmu_dir)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)


def host(cc: str, sensors: Path, algorithm: int, real: str, tmp: Path) -> tuple:
    exe = tmp / f"timing_{real}"
    flags = ["-DFTADRC_FLOAT"] if real == "float" else []
    subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", *flags, f"-I{CTL}",
                    str(HERE / "ftadrc_c_timing.c"), str(CTL / "ftadrc.c"), "-lm", "-o",
                    str(exe)], check=True)
    out = subprocess.run([str(exe), str(sensors), str(algorithm), "5"], check=True,
                         capture_output=True, text=True).stdout.split()
    return int(out[0]), float(out[1]), float(out[2]), float(out[3])


# -- Cortex-M4 ------------------------------------------------------------------------------
def _cycles(mnemonic: str, operands: str, taken: bool) -> int:
    m = mnemonic.split(".")[0]
    if m in ("vdiv", "vsqrt"):
        return 14
    if m in ("sdiv", "udiv"):
        return 12
    if m in ("vmla", "vmls", "vfma", "vfms", "vnmla", "vnmls"):
        return 3
    if m in ("push", "pop", "ldm", "ldmia", "stm", "stmia", "stmdb", "ldmdb", "vpush", "vpop",
             "vldmia", "vstmia", "vldmdb", "vstmdb"):
        regs = re.search(r"\{([^}]*)\}", operands)
        n = 0
        for part in (regs.group(1).split(",") if regs else []):
            part = part.strip()
            ends = re.match(r"([a-z]+)(\d+)-[a-z]+(\d+)", part)
            n += int(ends.group(3)) - int(ends.group(2)) + 1 if ends else 1
        if m.startswith("v") and regs and regs.group(1).strip().startswith("d"):
            n *= 2                                  # a D register is two words
        return 1 + n + (2 if "pc" in operands and m in ("pop", "ldm", "ldmia") else 0)
    if m in ("ldrd", "strd"):
        return 3
    if m.startswith("ldr") or m.startswith("str") or m in ("vldr", "vstr"):
        return 2
    if m in ("b", "bl", "bx", "blx", "cbz", "cbnz") or (m.startswith("b") and len(m) <= 3
                                                          and m not in ("bic", "bfi", "bfc")):
        return 3 if taken else 1
    return 1


def m4_count(elf: Path, qemu_cmd: list[str]) -> dict[int, list[tuple[int, int]]]:
    """Per algorithm: (instructions, estimated cycles) of each sample, from QEMU's trace of
    executed instructions (read as it streams: a soft-float run is tens of millions of lines)."""
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    insn = {}
    for line in dis.splitlines():
        mt = re.match(r"\s+([0-9a-f]+):\s+([0-9a-f]{4}(?: [0-9a-f]{4})?)\s+\t(\S+)\s*(.*)", line)
        if mt:
            size = 4 if " " in mt.group(2) else 2
            insn[int(mt.group(1), 16)] = (size, mt.group(3), mt.group(4))
    syms = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True,
                          text=True).stdout
    mark = next(int(line.split()[0], 16) for line in syms.splitlines()
                if line.split()[-1] == "mark")
    cost_taken, cost_not = {}, {}
    for pc, (size, mn, ops) in insn.items():
        cost_taken[pc] = _cycles(mn, ops, True)
        cost_not[pc] = _cycles(mn, ops, False)
    per: list[tuple[int, int]] = []
    n = cyc = 0
    marks = 0
    prev = None
    proc = subprocess.Popen(qemu_cmd, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            text=True, bufsize=1 << 20)
    for line in proc.stdout:
        b = line.find("[")
        if b < 0:
            continue
        pc = int(line[b + 10:b + 18], 16)       # "[cs_base/pc/...": 8 hex digits each
        if prev is not None:
            size = insn.get(prev, (2,))[0]
            cyc += (cost_not if pc == prev + size else cost_taken).get(prev, 1)
            n += 1
        prev = pc
        if pc == mark:
            if marks:
                per.append((n, cyc))
            marks += 1
            n = cyc = 0
    proc.wait()
    # marks: samples 0..N of algorithm 0 (N + 1 marks), then the same for algorithm 1; the
    # span between the two groups is the second ftadrc_init
    m = M4_SAMPLES
    return {0: per[0:m], 1: per[m + 1:2 * m + 1]}


def cortex_m4(sensors: Path, tmp: Path) -> list[str]:
    if not (shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")):
        return ["Cortex-M4: not measured (needs arm-none-eabi-gcc, libnewlib-arm-none-eabi and "
                "qemu-system-arm; Debian: apt-get install gcc-arm-none-eabi "
                "libnewlib-arm-none-eabi qemu-system-arm)"]
    with open(sensors) as f:
        rows = list(csv.reader(f))[1:M4_SAMPLES + 1]
    with open(tmp / "samples.h", "w") as f:
        f.write(f"#define N_SAMPLES {len(rows)}\n"
                "static const ftadrc_real samples[N_SAMPLES][10] = {\n")
        for r in rows:
            f.write("{" + ",".join(repr(float.fromhex(x)) for x in r[1:11]) + "},\n")
        f.write("};\n")
    lines = []
    for label, flags in (("float, FPv4-SP", ["-DFTADRC_FLOAT"]),
                         ("double, software", [])):
        elf = tmp / "m4.elf"
        subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-O2", "-mcpu=cortex-m4", "-mthumb",
                        "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-ffp-contract=off",
                        "-fno-math-errno", *flags, "-nostartfiles", "-T", str(M4 / "link.ld"),
                        f"-I{tmp}", f"-I{CTL}", str(M4 / "m4_main.c"), str(CTL / "ftadrc.c"),
                        "-lm", "-lc", "-lgcc", "-o", str(elf)], check=True)
        per = m4_count(elf, ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4",
                             "-nographic", "-semihosting", "-kernel", str(elf), "-singlestep",
                             "-d", "exec,nochain", "-D", "/dev/stdout"])
        for a, name in ((0, "FTADRC"), (1, "ADRC")):
            ins = [n for n, _ in per[a]]
            cyc = [c for _, c in per[a]]
            mean_c = sum(cyc) / len(cyc)
            lines.append(f"  {name:6s} {label:17s} instructions/sample mean {sum(ins) / len(ins):7.0f}"
                         f"  max {max(ins):6d} | est. cycles mean {mean_c:7.0f}  max {max(cyc):6d}"
                         f" | at 72 MHz {mean_c / CLOCK_HZ * 1e6:6.1f} us mean,"
                         f" {max(cyc) / CLOCK_HZ * 1e6:6.1f} us max"
                         f" ({100 * max(cyc) / BUDGET_CYCLES:.1f} % of 1 ms)")
    return ["Cortex-M4 (QEMU mps2-an386, instruction trace; cycles estimated, see docstring), "
            f"first {M4_SAMPLES} samples of the FTADRC recording:"] + lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=30.0)
    ap.add_argument("--fmu-dir", type=Path, default=None)
    ap.add_argument("--skip-m4", action="store_true")
    ap.add_argument("--m4-only", type=Path, metavar="SENSORS_CSV",
                    help="only the Cortex-M4 part, on this recording")
    args = ap.parse_args(argv)
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        print("no C compiler: nothing to measure")
        return 0
    with tempfile.TemporaryDirectory(prefix="bench_ftadrc_c_") as t:
        tmp = Path(t)
        if args.m4_only:
            for line in cortex_m4(args.m4_only, tmp):
                print(line)
            return 0
        print(f"Controller in C: host {cc} -O2 -ffp-contract=off, paper scenario "
              f"{args.stop_time:g} s recorded (best of 5)")
        print(f"  {'case':6s} {'build':7s} {'samples':>8s} {'ns/sample':>10s} "
              f"{'max |d duty|':>13s} {'RMS d duty':>11s}   (target <= 2000 ns)")
        for a, case in ((0, "ftadrc"), (1, "adrc")):
            sensors = tmp / f"{case}.csv"
            record(args.stop_time, case, sensors, args.fmu_dir)
            for real in ("double", "float"):
                n, ns, dmax, drms = host(cc, sensors, a, real, tmp)
                print(f"  {case:6s} {real:7s} {n:8d} {ns:10.1f} {dmax:13.3g} {drms:11.3g}")
        if not args.skip_m4:
            for line in cortex_m4(tmp / "ftadrc.csv", tmp):
                print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
