"""The machine's own 2-process ceiling: the same pure-Python loop in 1 process, then in 2 at once."""
import multiprocessing as mp, time
def work(_):
    s = 0
    for i in range(6_000_000):
        s += i * i % 7
    return s
if __name__ == "__main__":
    rows = []
    for rep in range(3):
        t = time.perf_counter(); work(0); work(0); one = time.perf_counter() - t
        with mp.Pool(2) as p:
            t = time.perf_counter(); p.map(work, [0, 1]); two = time.perf_counter() - t
        rows.append(one / two); print(f"2 loops serial {one:.2f} s, in 2 processes {two:.2f} s: {one/two:.2f}x", flush=True)
    rows.sort(); print("median", rows[1])
