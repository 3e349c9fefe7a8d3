"""Measured frequency-response data read from CSV: both layouts, lookups, notes and every bad input."""

import math
import os
import pathlib

import numpy as np
import pytest

from qftopt.errors import SpecError
from qftopt.spec import frd
from qftopt.spec.frd import FrdData, FrdMember, read_frd

WHERE = "blocks.Pm.frd"
CART = "member,omega,real,imag\n"
POLAR = "member,omega,magnitude_db,phase_deg\n"


def write(tmp_path, text, name="frd.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


def error(path):
    with pytest.raises(SpecError) as info:
        read_frd(path, WHERE)
    err = info.value
    assert err.file == str(path) and err.path == WHERE
    return err


def rows(label, omegas, values):
    return "".join(f"{label},{float(w)!r},{complex(z).real!r},{complex(z).imag!r}\n" for w, z in zip(omegas, values))


# --- reading ---------------------------------------------------------------------------------

def test_both_layouts_give_the_same_values(tmp_path):
    rng = np.random.default_rng(7)
    omega = np.logspace(-1, 3, 25)
    data = {label: rng.normal(size=25) * 10.0 ** rng.uniform(-3, 3, 25) + 1j * rng.normal(size=25)
            for label in ("a", "b")}
    cart = CART + "".join(rows(label, omega, z) for label, z in data.items())
    polar = POLAR + "".join(
        f"{label},{float(w)!r},{20 * math.log10(abs(v))!r},{math.degrees(float(np.angle(v)))!r}\n"
        for label, z in data.items() for w, v in zip(omega, z))
    one = read_frd(write(tmp_path, cart, "cart.csv"))
    two = read_frd(write(tmp_path, polar, "polar.csv"))
    assert one.labels == two.labels == ["a", "b"]
    for m1, m2 in zip(one.members, two.members):
        assert isinstance(m1, FrdMember) and m1.values.dtype == complex and m1.omega.dtype == float
        np.testing.assert_array_equal(m1.omega, omega)
        np.testing.assert_array_equal(m2.omega, omega)
        np.testing.assert_array_equal(m1.values, data[m1.label])
        np.testing.assert_allclose(m2.values, m1.values, rtol=1e-12, atol=0)


def test_polar_layout_follows_the_formula(tmp_path):
    data = read_frd(write(tmp_path, POLAR + "p,1,20,90\np,2,-6,-180\np,3,0,0\n"))
    expected = [10 * np.exp(0.5j * np.pi), 10 ** (-6 / 20) * np.exp(-1j * np.pi), 1]
    np.testing.assert_allclose(data.members[0].values, expected, rtol=1e-15, atol=1e-15)


def test_members_keep_the_order_of_first_appearance_and_their_text(tmp_path):
    text = CART + "10,1,1,0\n2,1,2,0\n10,2,3,0\nb,1,4,0\n2,2,5,0\nb,2,6,0\n"
    data = read_frd(write(tmp_path, text))
    assert isinstance(data, FrdData) and data.labels == ["10", "2", "b"]
    assert [m.values.real.tolist() for m in data.members] == [[1, 3], [2, 5], [4, 6]]
    assert data.notes == ()


def test_column_order_is_free_and_whitespace_is_stripped(tmp_path):
    text = " imag , real,omega ,  member\n0.5, 1.5, 1.0, m 1\n-0.5, 2.5, 2.0,m 1 \n"
    data = read_frd(write(tmp_path, text))
    assert data.labels == ["m 1"]
    np.testing.assert_array_equal(data.members[0].omega, [1.0, 2.0])
    np.testing.assert_array_equal(data.members[0].values, [1.5 + 0.5j, 2.5 - 0.5j])


def test_comments_blank_lines_byte_order_mark_and_quotes(tmp_path):
    text = '# motor, measured\n\nmember,omega,real,imag\n  # a comment\n"a, left",1,1,0\n   \n"a, left",2,2,0\n'
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    data = read_frd(path)  # a PathLike is accepted
    assert data.file == str(path) and data.labels == ["a, left"]
    np.testing.assert_array_equal(data.members[0].values, [1, 2])


def test_arrays_are_read_only(tmp_path):
    member = read_frd(write(tmp_path, CART + "a,1,1,0\na,2,2,0\n")).members[0]
    with pytest.raises(ValueError):
        member.omega[0] = 5.0
    with pytest.raises(ValueError):
        member.values[0] = 5.0


# --- lookups ---------------------------------------------------------------------------------

@pytest.fixture
def two_members(tmp_path):
    text = CART + rows("a", [1.0, 2.0, 3.0, 4.0], [1, 2, 3, 4]) + rows("b", [2.0, 3.0, 4.0, 5.0], [20, 30, 40, 50])
    return read_frd(write(tmp_path, text))


def test_common_omega_is_sorted_and_exact(tmp_path, two_members):
    np.testing.assert_array_equal(two_members.common_omega(), [2.0, 3.0, 4.0])
    # 1.0 and its next float are different frequencies: only exact equality counts
    near = float(np.nextafter(1.0, 2.0))
    data = read_frd(write(tmp_path, CART + rows("a", [1.0, 3.0], [1, 3]) + rows("b", [near, 3.0], [1, 3])))
    np.testing.assert_array_equal(data.common_omega(), [3.0])


def test_at_returns_the_data_values_exactly(two_members):
    np.testing.assert_array_equal(two_members.at("b", np.array([4.0, 2.0])), [40, 20])
    np.testing.assert_array_equal(two_members.at("a", two_members.common_omega()), [2, 3, 4])
    # within 1e-12 relative a frequency matches; the shape of omega is kept
    got = two_members.at("a", np.array([[3.0 * (1 + 5e-13), 1.0 * (1 - 5e-13)]]))
    assert got.shape == (1, 2)
    np.testing.assert_array_equal(got, [[3, 1]])


def test_at_never_interpolates(two_members):
    with pytest.raises(ValueError, match=r"member 'a' has no data at omega = 2\.5 rad/s"):
        two_members.at("a", np.array([2.0, 2.5, 1.7]))
    with pytest.raises(ValueError, match=r"omega = 5\.0 rad/s"):
        two_members.at("a", np.array([5.0]))
    with pytest.raises(ValueError, match="no data at omega"):
        two_members.at("a", np.array([3.0 * (1 + 3e-12)]))
    with pytest.raises(KeyError, match="no member 'c'"):
        two_members.at("c", np.array([2.0]))


# --- notes -----------------------------------------------------------------------------------

def test_note_for_a_member_with_other_frequencies(tmp_path):
    shared = [float(w) for w in range(1, 29)]
    own = [100.0 + w for w in range(12)]
    text = CART + rows("a", shared, [1] * 28) + rows("b", shared + own, [1] * 40) + rows("c", shared, [1] * 28)
    data = read_frd(write(tmp_path, text))
    assert data.notes == ("member 'b' has 40 frequencies, 12 of them not in member 'a''s set; "
                          "the checker uses the 28 frequencies all members share",)
    assert data.common_omega().size == 28


def test_note_counts_what_a_member_lacks_and_what_all_share(tmp_path):
    a = [float(w) for w in range(1, 31)]           # 30 frequencies
    b = a[2:] + [100.0 + w for w in range(12)]      # 28 of a's and 12 of its own
    c = a[:-5]                                      # lacks a's last 5: 23 shared with b
    text = CART + rows("a", a, [1] * 30) + rows("b", b, [1] * 40) + rows("c", c, [1] * 25)
    data = read_frd(write(tmp_path, text))
    assert data.notes == (
        "member 'b' has 40 frequencies, 12 of them not in member 'a''s set and lacks 2 of member 'a''s 30; "
        "the checker uses the 23 frequencies all members share",
        "member 'c' has 25 frequencies, lacks 5 of member 'a''s 30; "
        "the checker uses the 23 frequencies all members share",
    )
    assert data.common_omega().size == 23


def test_notes_are_capped(tmp_path, monkeypatch):
    monkeypatch.setattr(frd, "MAX_NOTES", 2)
    text = CART + rows("a", [1.0, 2.0, 3.0], [1, 1, 1])
    text += "".join(rows(f"m{k}", [1.0, 2.0], [1, 1]) for k in range(5))
    notes = read_frd(write(tmp_path, text)).notes
    assert len(notes) == 3 and notes[0].startswith("member 'm0' has 2 frequencies, lacks 1")
    assert notes[2] == ("3 more members have frequency sets that differ from member 'a''s; "
                        "the checker uses the 2 frequencies all members share")


# --- errors: the file ------------------------------------------------------------------------

def test_missing_file(tmp_path):
    err = error(str(tmp_path / "nope.csv"))
    assert err.line is None and "cannot read the FRD file" in str(err)
    assert str(err).startswith(f"{tmp_path / 'nope.csv'}: {WHERE}: ")


def test_a_folder_is_not_a_file(tmp_path):
    err = error(str(tmp_path))
    assert err.line is None and "not a regular file" in str(err)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads every file")
def test_unreadable_file(tmp_path):
    path = write(tmp_path, CART + "a,1,1,0\na,2,2,0\n")
    os.chmod(path, 0)
    try:
        err = error(path)
    finally:
        os.chmod(path, 0o600)
    assert err.line is None and "cannot read the FRD file" in str(err)


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.csv"
    path.write_bytes((CART + "mötor,1,1,0\nmötor,2,2,0\n").encode("latin-1"))
    err = error(str(path))
    assert err.line is None and "not UTF-8" in str(err)


def test_not_a_path():
    with pytest.raises(SpecError, match="expected the path of an FRD file, got int") as info:
        read_frd(3, WHERE)
    assert info.value.path == WHERE


def test_limits_are_200_mb_and_a_million_rows():
    assert frd.MAX_BYTES == 200_000_000 and frd.MAX_ROWS == 1_000_000


def test_a_file_larger_than_the_limit_is_refused_unread(tmp_path):
    path = tmp_path / "huge.csv"
    with open(path, "wb") as fh:
        fh.truncate(frd.MAX_BYTES + 1)  # sparse: instant, and never read
    err = error(str(path))
    assert err.line is None and "more than the limit of 200,000,000 bytes" in str(err)


def test_more_rows_than_the_limit_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(frd, "MAX_ROWS", 4)
    ok = write(tmp_path, CART + rows("a", [1.0, 2.0, 3.0, 4.0], [1] * 4), "ok.csv")
    assert read_frd(ok).members[0].omega.size == 4
    err = error(write(tmp_path, "# c\n" + CART + rows("a", [1.0, 2.0, 3.0, 4.0, 5.0], [1] * 5)))
    assert err.line == 7 and "more than 4 data rows, the limit" in str(err)


def test_empty_file(tmp_path):
    err = error(write(tmp_path, "# only a comment\n\n"))
    assert err.line is None and "empty" in str(err) and "'member, omega, real, imag'" in str(err)


def test_no_data_rows(tmp_path):
    err = error(write(tmp_path, "# c\n" + CART + "# nothing measured\n"))
    assert err.line is None and "header (line 2) but no data rows" in str(err)


# --- errors: the header ----------------------------------------------------------------------

def test_no_header(tmp_path):
    err = error(write(tmp_path, "# data\n\na,1,1,0\na,2,2,0\n"))
    assert err.line == 3 and "no header row" in str(err)
    assert "'member, omega, real, imag' or 'member, omega, magnitude_db, phase_deg'" in str(err)
    assert "found 'a', '1', '1', '0'" in str(err)


def test_missing_column(tmp_path):
    err = error(write(tmp_path, "#\nmember,omega,real\na,1,1\n"))
    assert err.line == 2 and "missing column 'imag'" in str(err)
    assert "found 'member', 'omega', 'real'" in str(err) and "magnitude_db, phase_deg" in str(err)


def test_missing_value_columns(tmp_path):
    err = error(write(tmp_path, "omega,member\n1,a\n"))
    assert err.line == 1 and "'real' and 'imag', or 'magnitude_db' and 'phase_deg'" in str(err)


def test_mixed_layouts(tmp_path):
    err = error(write(tmp_path, "member,omega,real,magnitude_db\na,1,1,0\n"))
    assert err.line == 1 and "mixes the two layouts: 'real' and 'magnitude_db'" in str(err)


def test_unknown_column(tmp_path):
    err = error(write(tmp_path, "\nmember,omega,real,imag,Real,gain\na,1,1,0,1,1\n"))
    assert err.line == 2
    assert "unknown columns column 5 'Real' (did you mean 'real'?), column 6 'gain'" in str(err)


def test_header_names_are_case_sensitive(tmp_path):
    err = error(write(tmp_path, "Member,omega,real,imag\na,1,1,0\n"))
    assert err.line == 1 and "column 1 'Member' (did you mean 'member'?)" in str(err)


def test_duplicate_column(tmp_path):
    err = error(write(tmp_path, "member,omega,real,imag,omega\na,1,1,0,1\n"))
    assert err.line == 1 and "column 'omega' appears twice (columns 2 and 5)" in str(err)


def test_column_without_a_name(tmp_path):
    err = error(write(tmp_path, "member,omega,real,imag,\na,1,1,0,\n"))
    assert err.line == 1 and "column 5 of the header has no name" in str(err) and "'imag'" in str(err)


# --- errors: the rows ------------------------------------------------------------------------

def test_wrong_number_of_fields(tmp_path):
    err = error(write(tmp_path, CART + "a,1,1,0\n\na,2,2\n"))
    assert err.line == 4 and "expected 4 fields (member, omega, real, imag), got 3" in str(err)


def test_malformed_quoting(tmp_path):
    err = error(write(tmp_path, CART + "a,1,1,0\n\"a\"x,2,2,0\n"))
    assert err.line == 3 and "malformed CSV" in str(err)


@pytest.mark.parametrize("layout, column", [
    (CART, 2), (CART, 3), (CART, 4), (POLAR, 2), (POLAR, 3), (POLAR, 4)])
@pytest.mark.parametrize("bad", ["abc", "nan", "inf", "-inf", ""])
def test_bad_number(tmp_path, layout, column, bad):
    fields = ["a", "3", "1", "0"]
    fields[column - 1] = bad
    err = error(write(tmp_path, layout + "a,1,1,0\n# c\na,2,1,0\n" + ",".join(fields) + "\n"))
    name = layout.strip().split(",")[column - 1]
    assert err.line == 5
    assert f"column {column} '{name}': expected a finite number, got {bad!r}" in str(err)


@pytest.mark.parametrize("bad", ["0", "-1", "-0.0"])
def test_omega_must_be_positive(tmp_path, bad):
    err = error(write(tmp_path, POLAR + f"a,{bad},1,0\na,2,2,0\n"))
    assert err.line == 2 and f"column 2 'omega': expected a frequency > 0 rad/s, got '{bad}'" in str(err)


def test_the_first_bad_column_is_named(tmp_path):
    err = error(write(tmp_path, "imag,omega,member,real\nx,-1,,y\n"))
    assert err.line == 2 and "column 1 'imag': expected a finite number, got 'x'" in str(err)


def test_magnitude_too_large(tmp_path):
    err = error(write(tmp_path, POLAR + "a,1,1e6,0\na,2,2,0\n"))
    assert err.line == 2 and "column 3 'magnitude_db': '1e6' dB is too large" in str(err)


@pytest.mark.parametrize("label", ["", "   ", '""'])
def test_empty_member_label(tmp_path, label):
    err = error(write(tmp_path, CART + "a,1,1,0\n" + f"{label},2,1,0\n"))
    assert err.line == 3 and "column 1 'member': the member label is empty" in str(err)


def test_repeated_frequency(tmp_path):
    err = error(write(tmp_path, CART + "a,1,1,0\nb,1,1,0\na,2,1,0\nb,2,1,0\na,2.0,1,0\n"))
    assert err.line == 6
    assert ("column 2 'omega': frequency 2.0 of member 'a' repeats the previous one, 2.0 on line 4; "
            "each member's rows must come in strictly increasing omega order") in str(err)


def test_decreasing_frequency(tmp_path):
    err = error(write(tmp_path, "omega,member,real,imag\n1,a,1,0\n3,a,1,0\n1,b,1,0\n2,a,1,0\n"))
    assert err.line == 5
    assert "column 1 'omega': frequency 2.0 of member 'a' is below the previous one, 3.0 on line 3" in str(err)


def test_member_with_one_frequency(tmp_path):
    err = error(write(tmp_path, CART + "a,1,1,0\n#\nb,1,1,0\na,2,1,0\n"))
    assert err.line == 4
    assert "member 'b' has 1 frequency (column 'omega'); each member needs at least 2" in str(err)


def test_no_frequency_common_to_all_members(tmp_path):
    err = error(write(tmp_path, CART + rows("a", [1.0, 2.0], [1, 1]) + rows("b", [3.0, 4.0], [1, 1])))
    assert err.line is None
    assert "no frequency (column 'omega') is common to all members: members 'a' and 'b' share no frequency" \
        in str(err)
    text = CART + rows("a", [1.0, 2.0], [1, 1]) + rows("b", [1.0, 3.0], [1, 1]) + rows("c", [2.0, 3.0], [1, 1])
    err = error(write(tmp_path, text))
    assert err.line is None
    assert "none of the 1 frequency that members 'a', 'b' share is in member 'c'" in str(err)


def test_error_is_one_line_with_file_line_and_path(tmp_path):
    path = write(tmp_path, CART + "a,1,nan,0\n")
    err = error(pathlib.Path(path))
    assert str(err) == f"{path}:2: {WHERE}: column 3 'real': expected a finite number, got 'nan'"
