"""Where the package's share data (config/, sim/, launch/) is, installed or in a source checkout.
"""
import os
from functools import lru_cache

PACKAGE = 'fo_control_ros'
_SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@lru_cache(maxsize=1)
def share_dir() -> str:
    """share/fo_control_ros of the install (ament index), else the source checkout root."""
    # A source checkout wins: editing sim/*.yaml must take effect without reinstalling.
    if os.path.isfile(os.path.join(
            _SOURCE_ROOT, 'package.xml')) and os.path.isdir(os.path.join(_SOURCE_ROOT, 'sim')):
        return _SOURCE_ROOT
    try:
        from ament_index_python.packages import get_package_share_directory
        return get_package_share_directory(PACKAGE)
    except Exception as exc:  # ament_index_python absent or package not indexed
        raise FileNotFoundError(
            f'cannot find share/{PACKAGE}: not a source checkout and ament index lookup failed '
            f'({exc})'
        ) from exc


def share_path(*parts: str) -> str:
    return os.path.join(share_dir(), *parts)


def link_share(prefix: str) -> str:
    """For an editable install (which skips data_files): index the package under prefix and point
    prefix/share/fo_control_ros at the source tree, as `colcon build --symlink-install` does."""
    index = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages')
    os.makedirs(index, exist_ok=True)
    open(os.path.join(index, PACKAGE), 'a').close()
    link = os.path.join(prefix, 'share', PACKAGE)
    if os.path.islink(link):
        os.unlink(link)
    if not os.path.exists(link):
        os.symlink(_SOURCE_ROOT, link)
    return link


if __name__ == '__main__':
    import sys
    print(link_share(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
