"""A session names the host it was created on: what decides the last bits of its results."""

from aia_engine.data.host import cpu_model, host_description, kernel_signature
from aia_engine.data.journal import read_journal
from aia_engine.data.session import Session, SessionSpec
from aia_engine.teach.methods import method


def test_a_new_session_names_its_host_in_its_description_and_created_event(tmp_path):
    spec = SessionSpec(task="push_button", method="aia", initial_demos=1, eval_episodes=1)
    session = Session.create(tmp_path / "s", spec, method("aia").as_dict(), {"name": "typical"})
    host = session.description["host"]
    assert set(host) == {"machine", "cpu", "torch_cpu_capability", "numpy_simd"}
    assert host == host_description() and host["cpu"] and host["torch_cpu_capability"]
    created = read_journal(tmp_path / "s" / "journal.jsonl").events[0]
    assert created["event"] == "created" and created["host"] == host
    assert Session.open(tmp_path / "s").description["host"] == host


def test_the_cpu_model_is_read_from_cpuinfo_and_the_signature_names_the_kernels(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 9B45\nflags\t: fpu\n")
    assert cpu_model(info) == "AMD EPYC 9B45"
    assert cpu_model(tmp_path / "missing")  # falls back to what platform knows, never empty
    host = {"torch_cpu_capability": "AVX2", "numpy_simd": ["X86_V3"]}
    assert kernel_signature(host) == "torch AVX2, numpy X86_V3"
    assert kernel_signature({**host, "numpy_simd": []}) == "torch AVX2, numpy baseline"
