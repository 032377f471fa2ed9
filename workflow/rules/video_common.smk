# Helpers of video.smk: the videos' paths (all_targets() includes them) and their report entries.
from dpm.scenarios import episodes as split_episodes


def scenario_videos(scenario):
    """One video per test episode of `scenario`."""
    episodes = range(
        split_episodes(SCENARIOS[scenario], config["simulate"]["episodes"], "test")
    )
    return [res(f"videos/{scenario}/ep{e:02d}.mp4") for e in episodes]


def hri_videos():
    """One video per HRI test subject."""
    return [res(f"videos/hri/{s}.mp4") for s in HRI_FOLDS["test"]]


def video_targets():
    """Every video (all_targets() includes them)."""
    return [v for sc in SCENARIOS for v in scenario_videos(sc)] + hri_videos()


def videos(paths, caption, subcategory):
    """Each video a report() output, under Videos / subcategory, with its caption."""
    return [_video_report(p, caption, subcategory) for p in paths]


def _video_report(path, caption, subcategory):
    return report(path, caption=caption, category="Videos", subcategory=subcategory)
