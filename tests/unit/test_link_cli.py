"""`exoframe link ...` through the real CLI entry point, and a short real run of the link benchmark."""

import pytest

pytest.importorskip("zenoh")

from cryptography import x509  # noqa: E402

from exoframe.bench.link import bench_link  # noqa: E402
from exoframe.cli.main import main  # noqa: E402


def test_make_certs_command_writes_loadable_files_and_refuses_a_second_time(tmp_path, capsys):
    d = tmp_path / "lab"
    assert main(["link", "make-certs", str(d), "--station", "exo-pc", "--station", "robot-pc",
                 "--host", "192.168.1.20"]) == 0
    cert = x509.load_pem_x509_certificate((d / "robot-pc.pem").read_bytes())
    cert.verify_directly_issued_by(x509.load_pem_x509_certificate((d / "ca.pem").read_bytes()))
    assert main(["link", "check", str(d / "robot-pc.toml")]) == 0
    assert "security mode mtls" in capsys.readouterr().out
    assert main(["link", "make-certs", str(d)]) == 2  # existing lab: refused, nothing replaced
    assert "refusing to overwrite" in capsys.readouterr().err


def test_check_command_shows_the_certificate_role_binding(tmp_path, capsys):
    assert main(["link", "make-certs", str(tmp_path)]) == 0
    assert "--link-config" in capsys.readouterr().out
    assert main(["link", "check", str(tmp_path / "slave.toml")]) == 0
    assert "only the certificate 'exoframe master'" in capsys.readouterr().out


def test_check_command_rejects_a_bad_security_file(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('mode = "mtls"\n')
    assert main(["link", "check", str(f)]) == 2
    assert "needs a [tls] section" in capsys.readouterr().err


def test_bench_link_short_run_reports_both_transports():
    res = bench_link(60)
    for rate in ("1000hz", "500hz"):
        z, u = res[rate]["zenoh"], res[rate]["udp"]
        assert z["sent"] == u["sent"] == 60
        assert z["lost"] == 0 and u["lost"] == 0  # loopback, 60 records: nothing may go missing
        assert 0 < u["p50_us"] and 0 < z["p50_us"] <= z["p99_us"] <= z["max_us"]
        assert res[rate]["ratio_p50"] == pytest.approx(z["p50_us"] / u["p50_us"])
    assert res["p99_us"] == res["1000hz"]["zenoh"]["p99_us"]
    with pytest.raises(ValueError, match="n must be"):
        bench_link(3)
