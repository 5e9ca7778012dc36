"""``cobot-design export-c``: write C99 code of the model functions."""

from __future__ import annotations

import argparse

from ..codegen.c_export import export_c, model_function_names
from ..params import load_params


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-c`` command to ``sub``."""
    p = sub.add_parser(
        "export-c",
        help="export the model functions as self-contained C99 code",
        description=(
            "Generate C99 source, header, an example main.c, a Makefile and a README for "
            "the model functions (CasADi code generation; no heap allocation). By "
            "default every model function of the paper's robot, parameters compiled in."
        ),
    )
    p.add_argument("--out", default="cobot_c", help="output folder (default: cobot_c)")
    p.add_argument(
        "--functions",
        nargs="+",
        default=None,
        metavar="NAME",
        help="model functions to export (default: all; see --list)",
    )
    p.add_argument(
        "--params",
        default=None,
        help="TOML parameter file ([cobot] or [chain]); default: the paper's robot",
    )
    p.add_argument("--name", default="cobot_model", help="base name of NAME.c/NAME.h")
    p.add_argument("--prefix", default="", help="prefix for the C function names")
    p.add_argument(
        "--params-as-input",
        action="store_true",
        help="keep the parameter vector p as last input instead of compiling it in",
    )
    p.add_argument("--real-type", choices=["double", "float"], default="double")
    p.add_argument("--int-type", default="long long int", help="C type of casadi_int")
    p.add_argument(
        "--avoid-stack", action="store_true", help="keep intermediates in w, not the stack"
    )
    p.add_argument("--no-example", action="store_true", help="write only the .c and .h files")
    p.add_argument("--list", action="store_true", help="list the model functions and exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``export-c``."""
    params = load_params(args.params) if args.params else None
    if args.list:
        for name in model_function_names(params):
            print(name)
        return 0
    out = export_c(
        args.functions,
        args.out,
        name=args.name,
        params=params,
        bind_params=not args.params_as_input,
        prefix=args.prefix,
        real_type=args.real_type,
        int_type=args.int_type,
        avoid_stack=args.avoid_stack,
        example=not args.no_example,
    )
    for path in out.files:
        print(f"wrote {path}")
    for f in out.functions:
        print(f"  {f.name}: arg[{f.sz_arg}] res[{f.sz_res}] iw[{f.sz_iw}] w[{f.sz_w}]")
    return 0
