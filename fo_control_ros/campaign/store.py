"""Campaign results on disk: DIR/results.parquet, one row per cell, written incrementally.

While a campaign runs, finished rows go to DIR/parts/part-*.parquet (one small file per flush,
written to a temporary name and renamed, so a killed campaign never leaves half a file). At the end
(also after an interruption) the parts are merged into results.parquet and removed. A cell is done
when its cell_id is in results.parquet or a part; an `engine:` error (a cell lost with its worker
more often than the scheduler allows) is not done and is retried by the next run.
"""
import glob
import os
import time
import uuid

import pyarrow as pa
import pyarrow.parquet as pq

from fo_control_ros.campaign.cell import BASE_COLUMNS, metric_columns

RESULTS = 'results.parquet'


def schema(metric_names) -> pa.Schema:
    types = {'string': pa.string(), 'int64': pa.int64(), 'float64': pa.float64(),
             'bool': pa.bool_()}
    fields = [pa.field(n, types[t]) for n, t in BASE_COLUMNS]
    fields += [pa.field(c, pa.float64()) for c in metric_columns(metric_names)]
    return pa.schema(fields)


class ResultStore:
    def __init__(self, outdir: str, metric_names):
        self.dir = outdir
        self.parts = os.path.join(outdir, 'parts')
        os.makedirs(self.parts, exist_ok=True)
        self.schema = schema(metric_names)

    @property
    def results_path(self) -> str:
        return os.path.join(self.dir, RESULTS)

    def _files(self) -> list:
        files = sorted(glob.glob(os.path.join(self.parts, 'part-*.parquet')))
        return ([self.results_path] if os.path.isfile(self.results_path) else []) + files

    def read(self) -> pa.Table:
        tables = [pq.read_table(f) for f in self._files()]
        if not tables:
            return self.schema.empty_table()
        return pa.concat_tables(tables, promote_options='permissive')

    def done(self, retry_errors: bool = False) -> set:
        """cell_ids already finished (engine errors never count; with retry_errors no error does).
        """
        t = self.read()
        if not t.num_rows:
            return set()
        ids, errs = t.column('cell_id').to_pylist(), t.column('error').to_pylist()
        return {i for i, e in zip(ids, errs) if not (e or '').startswith('engine:')
                and not (retry_errors and e)}

    def append(self, rows: list) -> str | None:
        if not rows:
            return None
        table = pa.Table.from_pylist([{f.name: r.get(f.name) for f in self.schema} for r in rows],
                                     schema=self.schema)
        name = f'part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet'
        tmp = os.path.join(self.parts, '.' + name)
        pq.write_table(table, tmp)
        os.replace(tmp, os.path.join(self.parts, name))
        return name

    def merge(self) -> int:
        """Fold the parts into results.parquet (one row per cell_id, the newest wins); rows kept.
        """
        files = self._files()
        if not files:
            return 0
        table = self.read()
        # newest row per cell (a retried engine error replaces the old row)
        order = sorted(range(table.num_rows), key=lambda i: table.column('finished_at')[i].as_py()
                       or 0.0)
        last = {}
        for i in order:
            last[table.column('cell_id')[i].as_py()] = i
        keep = sorted(last.values(), key=lambda i: table.column('cell_id')[i].as_py())
        table = table.take(pa.array(keep, type=pa.int64()))
        tmp = os.path.join(self.dir, '.' + RESULTS)
        pq.write_table(table, tmp)
        os.replace(tmp, self.results_path)
        for f in files:
            if f != self.results_path:
                os.remove(f)
        return table.num_rows
