"""Many photos: list them, detect in a process pool, report progress, honour cancellation, check sizes."""
from __future__ import annotations

import collections
import concurrent.futures as futures
import os
import time
from pathlib import Path

from ..core.errors import InputError
from ..core.lens import image_circle
from ..core.patterns import BoardSpec
from ..core.types import Observations
from ..core.views import UNREADABLE, WRONG_SIZE, PhotoRecord, view_names
from .clip_source import is_clip_input, is_video_path
from .errors import DetectionCancelledError, NoUsablePhotosError
from .ordering import ambiguity
from .photo import detect_photo, worker_init
from .progress import Progress, is_cancelled
from .report import DetectionReport

#: What a folder's files must end in to be tried as photos; anything else in a folder (a README, a
#: SOURCE.md, a .blend) is passed over without a word.
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".jpe", ".png", ".tif", ".tiff", ".bmp", ".dib", ".webp", ".exr", ".hdr",
                  ".pic", ".pbm", ".pgm", ".ppm", ".pnm", ".pxm", ".sr", ".ras", ".jp2")
#: Files that are ours or another tool's, not photos: given among the photos, each is refused by name.
NOT_PHOTOS = {".json": "a JSON file (observations or a calibration: give it alone, without photos)",
              ".yaml": "a YAML file", ".yml": "a YAML file", ".xml": "an XML file", ".txt": "a text file",
              ".md": "a text file", ".blend": "a .blend file", ".py": "a Python script", ".nk": "a Nuke script"}


def list_photos(paths: list[str | os.PathLike]) -> list[Path]:
    """Files given, and the image files directly inside the folders given (sorted by name).

    A folder's files that are not images by their suffix are passed over; hidden files too.
    Raises:
        InputError: a path that does not exist, a file given that is clearly not a photo (a JSON, a
            .blend ...), or nothing to read at all.
    """
    found: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found += sorted((p for p in path.iterdir() if p.is_file() and not p.name.startswith(".")
                             and p.suffix.lower() in IMAGE_SUFFIXES), key=lambda p: p.name)
        elif path.is_file():
            kind = NOT_PHOTOS.get(path.suffix.lower())
            if kind:
                raise InputError(f"{path} is {kind}, not a photo")
            found.append(path)
        else:
            raise InputError(f"{path} does not exist")
    seen, unique = set(), []
    for path in found:
        key = os.path.normcase(os.path.abspath(path))
        if key not in seen:
            seen.add(key)
            unique.append(path)
    if not unique:
        raise InputError(f"no photos in {', '.join(str(p) for p in paths)} (looked for {', '.join(IMAGE_SUFFIXES[:5])} "
                         f"...){_skipped_folders(paths)}")
    return unique


def _skipped_folders(paths: list[str | os.PathLike]) -> str:
    """The sub-folders of the folders given, which are not searched, for the "no photos" message."""
    folders = sorted(str(p) for raw in paths if Path(raw).is_dir()
                     for p in Path(raw).iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        return ""
    listed = " ".join(folders[:5]) + (f" (and {len(folders) - 5} more)" if len(folders) > 5 else "")
    return f"; folders inside are not searched: give them instead, e.g. {listed}"


#: With the worker count left to us, photos are detected in this process while the ones left would
#: take less than this much processor time here (estimated from the photos detected so far, cache
#: hits aside): a pool's start (a forkserver importing OpenCV, numpy and this package) costs about a
#: second, and on 2 cores it saves at most half of what is left. 30 photos of 640 x 480 (25 ms each)
#: stay here; 12 of 6 MP (0.25 s each) go to the pool (docs/detection.md, "Parallel").
POOL_MIN_SECONDS = 2.0


#: Photos handed to the threads at once, per thread (`_in_this_process`): results are taken in photo
#: order, and with only one a thread, a thread done first sat idle until the photo before its own was.
IN_FLIGHT = 2


def _timed_detect(job: tuple) -> tuple[PhotoRecord, float]:
    """`detect_photo` on one job, and the processor time this thread spent on it."""
    started = time.thread_time()
    result = detect_photo(*job)
    return result, time.thread_time() - started


def _in_this_process(jobs: list[tuple], workers: int, threads: int, finished, cancel) -> int:
    """Detect jobs here, in order, until the ones left look worth a pool of ``workers`` processes
    (POOL_MIN_SECONDS) or a cancel: the index of the first job not detected. The first photo is
    detected alone, which measures its cost; then up to ``threads`` photos at once on threads (OpenCV
    and numpy's large operations release the interpreter's lock), each finished in photo order."""
    seconds, detected = 0.0, 0

    def count(result: PhotoRecord, spent: float) -> None:
        nonlocal seconds, detected
        if not result.cached:
            seconds, detected = seconds + spent, detected + 1

    def costly(left: int) -> bool:
        return workers > 1 and left > 1 and detected > 0 and seconds / detected * left > POOL_MIN_SECONDS

    index = 0
    while index < len(jobs) and (index == 0 or threads <= 1):
        if is_cancelled(cancel):
            return index
        started = time.process_time()
        result = detect_photo(*jobs[index])
        count(result, time.process_time() - started)
        finished(index, result)
        index += 1
        if costly(len(jobs) - index):
            return index
    if index == len(jobs) or threads <= 1:
        return index
    submitted = index  # the next job to hand to a thread
    with futures.ThreadPoolExecutor(max_workers=threads) as executor:
        try:
            running: dict[int, futures.Future] = {}
            while index < len(jobs):
                if is_cancelled(cancel):
                    return index
                # IN_FLIGHT photos handed over a thread (one running, the next queued): a thread whose
                # photo ends before an earlier one's starts the next at once instead of waiting.
                while (submitted < len(jobs) and len(running) < IN_FLIGHT * threads
                       and not costly(len(jobs) - submitted)):
                    running[submitted] = executor.submit(_timed_detect, jobs[submitted])
                    submitted += 1
                if index not in running:  # the photos left go to the pool
                    return index
                # Short waits, so a cancel is seen within 0.1 s.
                futures.wait([running[index]], timeout=0.1)
                while index in running and running[index].done() and not is_cancelled(cancel):
                    result, spent = running.pop(index).result()
                    count(result, spent)
                    finished(index, result)
                    index += 1
            return index
        finally:
            # Cancelled, interrupted or handing over: no new photo starts; those on a thread finish.
            executor.shutdown(wait=True, cancel_futures=True)


def _run(jobs: list[tuple], workers: int, progress: Progress | None, cancel,
         adaptive: bool = False) -> list[PhotoRecord | None]:
    """Every job's record, in order (None where cancelled first). ``adaptive``: ``workers`` is only the
    most to use, and a pool starts only for what POOL_MIN_SECONDS says is worth one; until then the
    photos are detected here, on up to ``workers`` threads."""
    results: list[PhotoRecord | None] = [None] * len(jobs)
    done = 0

    def finished(index: int, result: PhotoRecord) -> None:
        nonlocal done
        results[index] = result
        done += 1
        if progress is not None:
            progress(done, len(jobs), result.view_name)

    first = 0  # the first job left for the pool
    if workers <= 1 or len(jobs) <= 1 or adaptive:
        first = _in_this_process(jobs, workers, workers if adaptive else 1, finished, cancel)
        if first == len(jobs) or is_cancelled(cancel):
            return results
    # Imported here: multiprocessing is no cost of the photos detected in this process.
    import concurrent.futures.process  # noqa: F401  (futures.process.BrokenProcessPool)

    from ..core.process_pool import pool_context, sigint_held, stop_pool

    executor, complete = None, False
    try:
        # The pool starts with Ctrl-C held (core/process_pool.py): its processes never see it, and a
        # Ctrl-C meanwhile arrives once the pool is up, so the `finally` below always ends the pool.
        with sigint_held():
            executor = futures.ProcessPoolExecutor(max_workers=workers, initializer=worker_init,
                                                   mp_context=pool_context([detect_photo.__module__]))
            pending = {executor.submit(detect_photo, *jobs[index]): index for index in range(first, len(jobs))}
        while pending:
            # Short waits, so a cancel is seen within 0.1 s even while a 24 MP photo is being searched.
            ready, _ = futures.wait(pending, timeout=0.1, return_when=futures.FIRST_COMPLETED)
            for future in ready:
                index = pending.pop(future)
                try:
                    result = future.result()
                except futures.process.BrokenProcessPool:
                    # A worker died (out of memory, killed): finish here, one photo at a time.
                    result = detect_photo(*jobs[index])
                finished(index, result)
            if is_cancelled(cancel):
                return results
        complete = True
    finally:
        # Cancelled or interrupted: queued photos are dropped and the workers ended at once.
        if executor is not None:
            stop_pool(executor, finished=complete)
    return results


def detect_photos(paths: list[str | os.PathLike], spec: BoardSpec, *, progress: Progress | None = None,
                  cancel=None, workers: int | None = None, cache_dir: str | os.PathLike | None = None,
                  debug_dir: str | os.PathLike | None = None) -> DetectionReport:
    """Detect the pattern in photos and build the observations of the usable ones.

    One video file or sequence pattern (``frames/####.png``) alone is read as a clip instead, with
    ``detect_clip``'s defaults (video.py).

    Args:
        paths: photo files and/or folders (every file directly inside a folder is tried).
        spec: the pattern.
        progress: called as progress(done, total, name) after each photo.
        cancel: a threading.Event (or any callable returning True) that stops the run.
        workers: processes; None = up to one per core, in this process while the photos left look
            cheap (POOL_MIN_SECONDS), 1 = in this process (what Blender must use: its
            sys.executable may be a Python that cannot see the extension's OpenCV).
        cache_dir: where to cache detections (see cache.py); None = no cache.
        debug_dir: write each photo with its points drawn and numbered there.
    Returns:
        DetectionReport; its observations hold only the detected photos of the common size, with
        view names from file names and point_ids into ``spec.object_points()``.
    Raises:
        InputError: a path does not exist, or there are no files.
        NoUsablePhotosError: no photo is usable (``error.report`` has the table).
        DetectionCancelledError: ``cancel`` was set (``error.report`` has what was done).
    """
    if is_clip_input(paths):
        from .video import detect_clip  # here: photos never need frame choice or tracking

        return detect_clip(paths[0], spec, progress=progress, cancel=cancel)
    videos = [str(p) for p in paths if is_video_path(p)]
    if videos:
        raise InputError(f"{videos[0]} is a video: give it alone, not with photos or other clips")
    photos = list_photos(paths)
    names = view_names(photos)
    adaptive = workers is None
    workers = check_workers(workers)
    spec_json = spec.to_json()
    jobs = [(str(p), n, spec_json, None if cache_dir is None else str(cache_dir),
             None if debug_dir is None else str(debug_dir)) for p, n in zip(photos, names)]
    results = _run(jobs, workers, progress, cancel, adaptive)
    report = _build_report(results, spec)
    if report.cancelled:
        done = len(report.photos)
        raise DetectionCancelledError(f"detection cancelled after {done} of {len(results)} photos", report)
    if report.observations is None:
        report.message = _nothing_found_message(report, spec)
        raise NoUsablePhotosError(report.message, report)
    return report


def check_workers(workers) -> int:
    """The worker count to use: None = one per core; anything else must be a whole number >= 1."""
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be a whole number of processes, 1 or more, not {workers!r}")
    return workers


def _common_size(records: list[PhotoRecord]) -> tuple[int, int] | None:
    """The size most detected photos share (ties: the first photo's). None if nothing was detected."""
    sizes = [r.image_size for r in records if r.detected]
    if not sizes:
        return None
    counts = collections.Counter(sizes)
    best = max(counts.values())
    return next(s for s in sizes if counts[s] == best)


def _build_report(results: list[PhotoRecord | None], spec: BoardSpec) -> DetectionReport:
    records = [r for r in results if r is not None]
    size = _common_size(records)
    for r in records:
        if r.detected and size and r.image_size != size:
            r.status = WRONG_SIZE
            r.reason = (f"{r.image_size[0]} x {r.image_size[1]} px, but the other photos are {size[0]} x {size[1]}; "
                        "all photos of one calibration must share one size")
    cancelled = len(records) < len(results)
    views = [r.view() for r in records if r.detected]
    photos = {r.view_name: os.path.abspath(r.path) for r in records if r.detected}
    observations = None
    if views and not cancelled:
        # Every readable photo of the calibration's size shows what the lens lights, board or not.
        circle = image_circle.estimate([r.thumbnail for r in records if r.image_size == size], size)
        observations = Observations(size, spec.board(), views, photos, circle)
    report = DetectionReport(observations, records, cancelled=cancelled)
    note = ambiguity(spec.type, spec.cols, spec.rows)
    if note:
        report.warnings.append(note)
    left_out = len(records) - len(views)
    if views and left_out:
        report.warnings.append(f"{left_out} of {len(records)} photos left out (see the table)")
    return report


def _nothing_found_message(report: DetectionReport, spec: BoardSpec) -> str:
    total = len(report.photos)
    unreadable = report.count(UNREADABLE)
    if unreadable == total:
        return f"none of the {total} file(s) is an image we can read"
    return (f"the {spec.describe()} was found in none of the {total - unreadable} readable photo(s); check the "
            "pattern options (or --board), and look at the photos with --debug-dir")
