"""Free-port function for loopback links (tests, `fo-control fly --sitl`)."""
import socket


def free_udp_port(host: str = '127.0.0.1') -> int:
    """A UDP port on host that nothing is bound to right now (the OS picks it)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, 0))
        return s.getsockname()[1]
    finally:
        s.close()
