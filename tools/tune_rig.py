# Copyright 2026 edob_hydraulics maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Tune EDOBNC, ARC and OBCC on the simulated rig with equal effort, and save the result.

Usage: ``.venv/bin/python tools/tune_rig.py [--out DIR] [--workers N]`` (about a minute
on 2 cores).

Runs params/studies/rig_tuning.yaml with the sweep (``edob_hydraulics.study``, the code of
``edob-sim sweep``; resumable in ``--out``, default out/tuning/rig) and saves, in the
repository:

- params/tuned/rig.yaml: ARC's and OBCC's best gains; ``edob-sim reproduce`` runs them so
  on the rig (Fig. 22 claims);
- params/tuned/rig_edobnc.yaml: EDOBNC's best gains by the same procedure; reproduce shows
  them beside the paper's gains, which EDOBNC keeps;
- docs/tuning/rig/: the sweep's REPORT.md, runs.jsonl (every run's metrics) and study.json.

A controller none of whose runs meets the study's criterion keeps its defaults; the file
says so. The selection is ``edob_hydraulics.study.tuning``.
"""

import json
import os
import shutil
import sys

from edob_hydraulics import study
from edob_hydraulics.cli.parsing import OneLineParser
from edob_hydraulics.study import tuning

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STUDY_FILE = os.path.join('params', 'studies', 'rig_tuning.yaml')
BASELINES_FILE = os.path.join('params', 'tuned', 'rig.yaml')
EDOBNC_FILE = os.path.join('params', 'tuned', 'rig_edobnc.yaml')
SAVED_DIR = os.path.join('docs', 'tuning', 'rig')
BASELINES = ('arc', 'obcc')
SAVED = (study.REPORT_FILE, study.RESULTS_FILE, study.STUDY_FILE)


def save(loaded, rows, root):
    """Write the two overlays and return their paths (relative to ``root``)."""
    written = []
    for path, controllers, title in (
            (BASELINES_FILE, BASELINES,
             'ARC and OBCC tuned on the simulated rig (params/profiles/rig.yaml), Fig. 22.'),
            (EDOBNC_FILE, ('edobnc',),
             'EDOBNC tuned on the simulated rig by the same procedure as ARC and OBCC.')):
        text = tuning.overlay_text(loaded, tuning.tuned_gains(loaded, rows, controllers), title)
        os.makedirs(os.path.dirname(os.path.join(root, path)), exist_ok=True)
        with open(os.path.join(root, path), 'w', encoding='utf-8') as stream:
            stream.write(text)
        written.append(path)
    return written


def _without_figures(path, out):
    """Replace the figure links of the saved REPORT.md by where the figures are."""
    with open(path, encoding='utf-8') as stream:
        lines = stream.read().split('\n')
    kept = []
    for line in lines:
        if line.startswith('- [') and f']({study.FIGURES_DIR}/' in line:
            continue
        kept.append(line)
        if line == '## Figures':
            kept += ['', f'Not kept in the repository: tools/tune_rig.py writes them to '
                         f'{out}/{study.FIGURES_DIR}/.']
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(kept))


def _relative_paths(path):
    """Write the saved study.json's files relative to the repository, not this machine."""
    with open(path, encoding='utf-8') as stream:
        content = json.load(stream)
    for key in ('study_file', 'params_file'):
        files = content.get(key)
        if isinstance(files, str):
            content[key] = os.path.relpath(os.path.abspath(files))
        elif isinstance(files, list):
            content[key] = [os.path.relpath(os.path.abspath(name)) for name in files]
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(content, stream, indent=2)
        stream.write('\n')


def main(argv=None):
    """Run the tuning study and save its result; return the exit status."""
    parser = OneLineParser(prog='tune_rig', description=__doc__.split('\n\n')[1])
    parser.add_argument('--out', default=os.path.join('out', 'tuning', 'rig'),
                        help='where the sweep runs (resumable; default out/tuning/rig)')
    parser.add_argument('--workers', type=int, default=None,
                        help='local worker processes (default: every core)')
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 0:
        parser.error(f'--workers: {args.workers} is negative')
    os.chdir(ROOT)   # the saved report names the repository's files relative to it
    loaded = study.load_study(STUDY_FILE)
    try:   # only a new or empty --out, or one this study's sweep made (its manifest)
        outcome, runs, rows = study.run_study(loaded, args.out, workers=args.workers)
        study.write_report(loaded, runs, rows, args.out)
    except study.DirectoryError as error:
        print(f'tune_rig: error: --out {error}', file=sys.stderr)
        return 2
    os.makedirs(SAVED_DIR, exist_ok=True)
    for name in SAVED:
        shutil.copyfile(os.path.join(args.out, name), os.path.join(SAVED_DIR, name))
    _without_figures(os.path.join(SAVED_DIR, study.REPORT_FILE), args.out)
    _relative_paths(os.path.join(SAVED_DIR, study.STUDY_FILE))
    written = save(loaded, rows.values(), ROOT)
    print(f'tune_rig: {outcome.planned} runs ({outcome.ok} ok, {outcome.failed} failed); '
          f'wrote {", ".join(written)} and {SAVED_DIR}/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
