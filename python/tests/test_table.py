import json

import numpy as np
import pytest

import lpvmpc
from conftest import TABLES


def test_load_save_bytes_round_trip(tmp, bess_table):
    data = bess_table.to_bytes()
    assert data == (TABLES / "besselmann_lpv.bin").read_bytes()
    assert lpvmpc.Table.from_bytes(data).to_bytes() == data
    out = tmp / "t.bin"
    bess_table.save(out)
    assert out.read_bytes() == data


def test_properties(bess_table, cli):
    t = bess_table
    assert (t.nz, t.nu, t.ntheta, t.input_degree, t.pieces) == (2, 1, 2, 1, 1)
    assert t.region_count == len(t.regions()) and t.law_count >= 1
    assert t.precision == "f64" and t.has_tree and not t.signed and t.signature_key_id is None
    assert t.approximation == [None] and t.rounding == [None]
    assert t.report is None
    inspect = cli("inspect", TABLES / "besselmann_lpv.bin").stdout
    assert t.spec_hash in inspect
    assert f"{t.region_count} regions" in inspect or str(t.region_count) in inspect
    f32 = lpvmpc.Table.load(TABLES / "besselmann_lpv_f32.bin")
    assert f32.precision == "f32" and f32.rounding[0] is not None


def test_corrupt_files_raise(tmp):
    data = bytearray((TABLES / "besselmann_lpv.bin").read_bytes())
    flipped = bytearray(data)
    flipped[len(flipped) // 2] ^= 0x40
    for bad in (bytes(flipped), bytes(data[:100]), b"", b"LPVMPCTB" + b"\0" * 64):
        with pytest.raises(lpvmpc.TableError):
            lpvmpc.Table.from_bytes(bad)
        path = tmp / "bad.bin"
        path.write_bytes(bad)
        with pytest.raises(lpvmpc.TableError, match="bad.bin"):
            lpvmpc.Table.load(path)
    with pytest.raises(OSError, match="missing.bin"):
        lpvmpc.Table.load(tmp / "missing.bin")
    with pytest.raises((OSError, lpvmpc.TableError)):
        lpvmpc.Table.load(tmp)


def test_evaluate_equals_the_cli(bess_table, cli):
    for z, th in [([1.0, -2.0], [0.3, 0.7]), ([-3.5, 4.25], [1.0, 0.0]), ([7.9, -9.0], [0.5, 0.5])]:
        u = bess_table.evaluate(z, th)
        r = cli("eval", TABLES / "besselmann_lpv.bin", "--z", ",".join(map(repr, z)),
                "--theta", ",".join(map(repr, th)), "--json", check=False)
        out = json.loads(r.stdout)
        if r.returncode == 0:
            assert list(u) == out["u"]
        else:
            pytest.fail(f"CLI eval failed at {z}: {r.stdout} {r.stderr}")


def test_evaluate_outside_and_bad_input(bess_table):
    with pytest.raises(lpvmpc.OutsideError) as e:
        bess_table.evaluate([50.0, 0.0], [0.3, 0.7])
    assert e.value.max_violation > bess_table.region_tolerance
    u = bess_table.evaluate([50.0, 0.0], [0.3, 0.7], fallback=True)
    assert u.shape == (1,) and np.isfinite(u).all()
    with pytest.raises(ValueError, match="z: expected shape"):
        bess_table.evaluate([1.0], [0.3, 0.7])
    with pytest.raises(ValueError):
        bess_table.evaluate([np.nan, 0.0], [0.3, 0.7])
    with pytest.raises(ValueError, match="simplex"):
        bess_table.evaluate([1.0, 0.0], [0.5, 0.6])
    with pytest.raises(ValueError):
        bess_table.evaluate("ab", [0.5, 0.5])


def test_evaluate_batch_equals_evaluate(bess_table):
    rng = np.random.default_rng(3)
    Z = rng.uniform(-14, 12, size=(400, 2))
    Th = rng.dirichlet([1, 1], size=400)
    out = bess_table.evaluate_batch(Z, Th)
    assert out["u"].shape == (400, 1) and out["status"].dtype == np.int32
    assert set(np.unique(out["status"])) == {0, 1}  # both inside and outside points
    for i in range(400):
        try:
            u = bess_table.evaluate(Z[i], Th[i])
        except lpvmpc.OutsideError:
            assert out["status"][i] == 1 and out["region"][i] == -1 and np.isnan(out["u"][i]).all()
        else:
            assert out["status"][i] == 0 and out["piece"][i] == 0 and out["region"][i] >= 0
            assert np.array_equal(out["u"][i], u)
    # One θ for every row.
    one = bess_table.evaluate_batch(Z, Th[0])
    assert np.array_equal(one["u"][0], out["u"][0], equal_nan=True)
    # Integer and list input are converted.
    assert bess_table.evaluate_batch([[1, -2]], [[0.5, 0.5]])["status"][0] == 0


def test_evaluate_batch_bad_input(bess_table):
    Z = np.zeros((5, 2))
    Th = np.full((5, 2), 0.5)
    with pytest.raises(ValueError, match="Z: expected shape"):
        bess_table.evaluate_batch(np.zeros(2), Th)
    with pytest.raises(ValueError, match="Z: expected shape"):
        bess_table.evaluate_batch(np.zeros((5, 3)), Th)
    with pytest.raises(ValueError, match="Theta: expected shape"):
        bess_table.evaluate_batch(Z, np.full((4, 2), 0.5))
    Zn = Z.copy()
    Zn[3, 1] = np.nan
    with pytest.raises(ValueError, match="row 3"):
        bess_table.evaluate_batch(Zn, Th)
    Tb = Th.copy()
    Tb[2] = [0.9, 0.3]
    with pytest.raises(ValueError, match="row 2.*simplex"):
        bess_table.evaluate_batch(Z, Tb)
    with pytest.raises(ValueError):
        bess_table.evaluate_batch([["a", "b"]], Th[:1])


def test_regions_reproduce_the_law(bess_table, bess_problem):
    regs = bess_table.regions(0)
    mono = bess_table.monomials(0)
    verts = bess_table.piece_vertices(0)
    np.testing.assert_array_equal(verts, np.eye(2))
    assert mono.shape == (2, 2)  # d = 1: λ1, λ2
    rng = np.random.default_rng(5)
    for _ in range(50):
        z = rng.uniform(-5, 5, 2)
        th = rng.dirichlet([1, 1])
        try:
            u = bess_table.evaluate(z, th)
        except lpvmpc.OutsideError:
            continue
        r = bess_table.evaluate_batch(z[None, :], th)["region"][0]
        reg = regs[r]
        zhat = sum(t * (A @ z) for t, A in zip(th, bess_problem.A))
        assert np.all(reg["H"] @ zhat <= reg["k"] + 1e-9)
        lam = np.prod(th[None, :] ** mono, axis=1)
        u_law = sum(l * (F @ zhat + g) for l, F, g in zip(lam, reg["F"], reg["g"]))
        np.testing.assert_allclose(u_law, u, rtol=1e-12, atol=1e-12)
        a, b = reg["value"]
        assert a.shape == (2,) and np.isfinite(b)
    with pytest.raises(IndexError, match="1 scheduling piece"):
        bess_table.regions(1)


def test_verify(bess_table, bess_problem, di_problem):
    rep = bess_table.verify(bess_problem, samples=200)
    assert rep["passed"] is True
    with pytest.raises(ValueError, match="different spec"):
        bess_table.verify(di_problem, samples=20)


def test_export_c_equals_the_cli(tmp, bess_table, cli):
    h, c = bess_table.export_c(tmp / "py", prefix="ctl")
    cli("export-c", TABLES / "besselmann_lpv.bin", "-o", tmp / "cli", "--name", "ctl")
    assert open(h).read() == (tmp / "cli" / "ctl.h").read_text()
    assert open(c).read() == (tmp / "cli" / "ctl.c").read_text()
    with pytest.raises(ValueError, match="export_c"):
        bess_table.export_c(tmp / "x", prefix="not an identifier")


def test_sign_and_verify_signature(tmp, bess_table, cli):
    pub = lpvmpc.keygen(tmp / "owner.key")
    with pytest.raises(OSError, match="never replaces"):
        lpvmpc.keygen(tmp / "owner.key")
    signed = bess_table.sign(tmp / "owner.key")
    assert signed.signed and signed.signature_key_id is not None
    assert signed.verify_signature(pub) is True
    # The CLI accepts the Python signature and the Python key.
    signed.save(tmp / "s.bin")
    cli("verify-signature", tmp / "s.bin", "--key", pub)
    other = lpvmpc.keygen(tmp / "other.key")
    with pytest.raises(lpvmpc.SignatureError, match="another key"):
        signed.verify_signature(other)
    with pytest.raises(lpvmpc.SignatureError, match="not signed"):
        bess_table.verify_signature(pub)
    with pytest.raises(lpvmpc.SignatureError):
        bess_table.sign(pub)  # a public key is not a secret key
    # Evaluation is unchanged by the signature.
    assert np.array_equal(signed.evaluate([1, -2], [0.3, 0.7]), bess_table.evaluate([1, -2], [0.3, 0.7]))
