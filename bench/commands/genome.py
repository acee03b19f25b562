"""Genome commands: validate, random, mirror, guide."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from bench.commands.common import input_file, nonneg_int, output_dir, output_file, positive_int
from sim.genome import GenotypeError, mirror, random_genome, read_genome, write_genome


def cmd_validate(args: argparse.Namespace) -> int:
    bad = 0
    for name in args.files:
        try:
            g = read_genome(name)
        except GenotypeError as exc:
            bad += 1
            for line in exc.problems:
                print(line, file=sys.stderr)
            continue
        if not args.quiet:
            kind = "phenotype" if g.is_phenotype else "genotype"
            print(f"{name}: valid {kind} ({g.species})")
    return 1 if bad else 0


def cmd_random(args: argparse.Namespace) -> int:
    out = output_file(args.out)
    rng = np.random.default_rng(args.seed)
    g = random_genome(rng, args.species, n_hidden=args.hidden, hall=not args.no_hall, name=args.name)
    write_genome(g, out)
    print(f"wrote {out} ({args.species}, seed {args.seed})")
    return 0


def cmd_mirror(args: argparse.Namespace) -> int:
    g = read_genome(input_file(args.file))
    out = output_file(args.out)
    write_genome(mirror(g), out)
    print(f"wrote {out} (mirrored phenotype of {args.file})")
    return 0


def cmd_guide(args: argparse.Namespace) -> int:
    from bench.guide import write_guide

    g = read_genome(input_file(args.file))
    out = output_dir(args.out, "guide directory")
    files = write_guide(g, out, source=args.file)
    print(f"wrote build guide to {out}/ ({len(files)} files: guide.md, index.html, "
          f"{len(files) - 2} level picture(s))")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check genotype/phenotype XML files")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("-q", "--quiet", action="store_true", help="print only problems")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("random", help="write a random genotype (thesis initialisation)")
    p.add_argument("--species", required=True, choices=("predator", "prey"))
    p.add_argument("--seed", type=nonneg_int, required=True)
    p.add_argument("--out", required=True, metavar="FILE")
    p.add_argument("--hidden", type=positive_int, default=9, help="hidden nodes (default 9)")
    p.add_argument("--no-hall", action="store_true", help="no Hall input (the 8-8-2 network)")
    p.add_argument("--name", default=None, help="label stored in the file")
    p.set_defaults(func=cmd_random)

    p = sub.add_parser("mirror", help="write the full symmetric phenotype of a genotype")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--out", required=True, metavar="FILE")
    p.set_defaults(func=cmd_mirror)

    p = sub.add_parser("guide", help="write a build guide (bill of materials, steps, pictures)")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--out", required=True, metavar="DIR")
    p.set_defaults(func=cmd_guide)
