//! fmi2GetFMUstate / SetFMUstate / FreeFMUstate and their serialisation. HevPlant supports them
//! (canGetAndSetFMUstate, canSerializeFMUstate): a restored state continues exactly as the original run, in the same
//! or another instance; null pointers, garbage, random and truncated bytes are refused with fmi2Error and a message
//! and change nothing. HevController does not support them: every call is fmi2Error with a message.

use hevsim_conformance::*;
use hevsim_fmi2::{Causality, VarType};
use hevsim_powertrain::cycle::DriveCycle;
use std::ptr::{null, null_mut};
use St::*;

/// `n` plant steps of 1 s from the instance's current time, following UDDS with a varying EM torque command;
/// returns the bits of every Real and Integer output after each step.
fn run(p: &Instance, n: usize) -> Vec<u64> {
    let cycle = DriveCycle::builtin("udds").unwrap();
    let outs = vrs_of_causality(Kind::Plant, Causality::Output, VarType::Real);
    let (sr, em) = (
        vr(Kind::Plant, "speed_ref"),
        vr(Kind::Plant, "em_torque_cmd"),
    );
    let (s, t0) = p.last_successful_time();
    assert_eq!(s, fmi2OK);
    let mut trace = Vec::new();
    for k in 0..n {
        let t = t0 + k as f64;
        let cmd = 80.0 * (t / 7.0).sin();
        assert_eq!(
            p.set_reals(&[sr, em], &[cycle.speed_at(t + 1.0), cmd]),
            fmi2OK
        );
        assert_eq!(p.step(t, 1.0), fmi2OK, "t = {t}: {:?}", p.messages());
        trace.extend(p.reals(&outs).iter().map(|x| x.to_bits()));
        trace.push(p.get_integer(vr(Kind::Plant, "gear")).1 as u64);
    }
    trace
}

fn plant_at(t: usize) -> Instance {
    let p = Instance::new(plant(), true);
    p.init();
    run(&p, t);
    p
}

#[test]
fn a_restored_state_continues_exactly_in_the_same_and_another_instance() {
    let p = plant_at(100);
    let (s, st) = p.get_fmu_state();
    assert_eq!(s, fmi2OK);
    let want = run(&p, 100);

    // Same instance, back in time.
    p.expect(fmi2OK, "fmi2SetFMUstate", |a, c| unsafe {
        (a.set_fmu_state)(c, st)
    });
    assert_eq!(p.last_successful_time(), (fmi2OK, 100.0));
    assert_eq!(run(&p, 100), want, "same instance after fmi2SetFMUstate");

    // Serialised, into a fresh instance still in instantiated state and into one at another time.
    let bytes = p.serialize(st).unwrap();
    for q in [Instance::new(plant(), true), plant_at(7)] {
        let (s, st2) = q.deserialize(&bytes);
        assert_eq!(s, fmi2OK, "{:?}", q.messages());
        q.expect(fmi2OK, "fmi2SetFMUstate", |a, c| unsafe {
            (a.set_fmu_state)(c, st2)
        });
        assert_eq!(q.state(), StepComplete);
        assert_eq!(run(&q, 100), want, "another instance after deserialisation");
        assert_eq!(q.free_fmu_state(st2), fmi2OK);
    }

    // fmi2GetFMUstate into an existing state overwrites it in place.
    let mut again = st;
    assert_eq!(unsafe { (p.api().get_fmu_state)(p.c, &mut again) }, fmi2OK);
    assert_eq!(again, st, "an existing FMUstate must be reused");
    assert_eq!(p.last_successful_time(), (fmi2OK, 200.0));
    let later = run(&p, 20);
    assert_eq!(unsafe { (p.api().set_fmu_state)(p.c, st) }, fmi2OK);
    assert_eq!(run(&p, 20), later);

    // fmi2FreeFMUstate sets the pointer to NULL; freeing NULL is a no-op.
    let mut s = st;
    p.expect(fmi2OK, "fmi2FreeFMUstate", |a, c| unsafe {
        (a.free_fmu_state)(c, &mut s)
    });
    assert!(s.is_null());
    p.expect(fmi2OK, "fmi2FreeFMUstate", |a, c| unsafe {
        (a.free_fmu_state)(c, &mut s)
    });
}

#[test]
fn a_state_taken_in_step_failed_restores_step_failed_and_an_earlier_one_recovers() {
    let p = plant_at(10);
    let (_, good) = p.get_fmu_state();
    assert_eq!(p.step(10.0, 1e12), fmi2Discard);
    assert_eq!(p.state(), StepFailed);
    let (s, failed) = p.get_fmu_state();
    assert_eq!(s, fmi2OK);
    // Recover from stepFailed with the state saved before the failed step (FMI 2.0 section 4.2.4).
    assert_eq!(unsafe { (p.api().set_fmu_state)(p.c, good) }, fmi2OK);
    assert_eq!(p.state(), StepComplete);
    assert_eq!(p.step(10.0, 1.0), fmi2OK);
    assert_eq!(unsafe { (p.api().set_fmu_state)(p.c, failed) }, fmi2OK);
    assert_eq!(p.state(), StepFailed);
    p.free_fmu_state(good);
    p.free_fmu_state(failed);
}

#[test]
fn null_pointers_are_refused() {
    let p = plant_at(3);
    let (_, st) = p.get_fmu_state();
    let mut n = 0usize;
    let mut buf = vec![0u8; 4096];
    let bytes = p.serialize(st).unwrap();
    unsafe {
        p.expect(fmi2Error, "fmi2GetFMUstate", |a, c| {
            (a.get_fmu_state)(c, null_mut())
        });
        p.expect(fmi2Error, "fmi2SetFMUstate", |a, c| {
            (a.set_fmu_state)(c, null_mut())
        });
        p.expect(fmi2Error, "fmi2FreeFMUstate", |a, c| {
            (a.free_fmu_state)(c, null_mut())
        });
        p.expect(fmi2Error, "fmi2SerializedFMUstateSize", |a, c| {
            (a.serialized_fmu_state_size)(c, null_mut(), &mut n)
        });
        p.expect(fmi2Error, "fmi2SerializedFMUstateSize", |a, c| {
            (a.serialized_fmu_state_size)(c, st, null_mut())
        });
        p.expect(fmi2Error, "fmi2SerializeFMUstate", |a, c| {
            (a.serialize_fmu_state)(c, null_mut(), buf.as_mut_ptr() as *mut fmi2Byte, buf.len())
        });
        p.expect(fmi2Error, "fmi2SerializeFMUstate", |a, c| {
            (a.serialize_fmu_state)(c, st, null_mut(), 4096)
        });
        let mut out: fmi2FMUstate = null_mut();
        p.expect(fmi2Error, "fmi2DeSerializeFMUstate", |a, c| {
            (a.de_serialize_fmu_state)(c, null(), bytes.len(), &mut out)
        });
        p.expect(fmi2Error, "fmi2DeSerializeFMUstate", |a, c| {
            (a.de_serialize_fmu_state)(
                c,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                null_mut(),
            )
        });
        assert!(out.is_null());
    }
    assert_eq!(p.state(), StepComplete);
    p.free_fmu_state(st);
}

#[test]
fn a_buffer_that_is_too_small_is_refused() {
    let p = plant_at(3);
    let (_, st) = p.get_fmu_state();
    let mut n = 0usize;
    assert_eq!(
        unsafe { (p.api().serialized_fmu_state_size)(p.c, st, &mut n) },
        fmi2OK
    );
    let mut buf = vec![0xAAu8; n + 16];
    for size in [0, 1, n / 2, n - 1] {
        let out = p.expect(fmi2Error, "fmi2SerializeFMUstate", |a, c| unsafe {
            (a.serialize_fmu_state)(c, st, buf.as_mut_ptr() as *mut fmi2Byte, size)
        });
        assert!(out.msgs[0].text.contains("smaller"), "{:?}", out.msgs);
        assert!(
            buf.iter().all(|&b| b == 0xAA),
            "a refused serialisation wrote into the buffer"
        );
    }
    // Exactly the size, and larger: fine; nothing written past the size.
    assert_eq!(
        unsafe {
            (p.api().serialize_fmu_state)(p.c, st, buf.as_mut_ptr() as *mut fmi2Byte, n + 16)
        },
        fmi2OK
    );
    assert!(buf[n..].iter().all(|&b| b == 0xAA));
    p.free_fmu_state(st);
}

#[test]
fn garbage_state_pointers_are_refused() {
    let p = plant_at(3);
    let before = p.serialize(p.get_fmu_state().1).unwrap();
    for seed in [11, 12, 13] {
        let mut g = garbage(seed);
        let gp = g.as_mut_ptr() as fmi2FMUstate;
        let mut n = 0usize;
        let mut buf = vec![0u8; 64];
        unsafe {
            p.expect(fmi2Error, "fmi2SetFMUstate", |a, c| {
                (a.set_fmu_state)(c, gp)
            });
            p.expect(fmi2Error, "fmi2SerializedFMUstateSize", |a, c| {
                (a.serialized_fmu_state_size)(c, gp, &mut n)
            });
            p.expect(fmi2Error, "fmi2SerializeFMUstate", |a, c| {
                (a.serialize_fmu_state)(c, gp, buf.as_mut_ptr() as *mut fmi2Byte, 64)
            });
            let mut s = gp;
            p.expect(fmi2Error, "fmi2FreeFMUstate", |a, c| {
                (a.free_fmu_state)(c, &mut s)
            });
            // fmi2GetFMUstate with a non-NULL pointer it did not make: a new state, the garbage untouched.
            let copy = g.clone();
            let mut s = gp;
            assert_eq!((p.api().get_fmu_state)(p.c, &mut s), fmi2OK);
            assert_ne!(s, gp);
            assert_eq!(
                g, copy,
                "fmi2GetFMUstate wrote into memory it did not allocate"
            );
            p.free_fmu_state(s);
        }
    }
    assert_eq!(p.state(), StepComplete);
    let (_, st) = p.get_fmu_state();
    assert_eq!(
        p.serialize(st).unwrap(),
        before,
        "refused calls changed the instance"
    );
    p.free_fmu_state(st);
}

#[test]
fn random_truncated_and_corrupt_bytes_are_refused() {
    let p = plant_at(30);
    let (_, st) = p.get_fmu_state();
    let good = p.serialize(st).unwrap();
    p.free_fmu_state(st);
    let want = {
        let q = plant_at(30);
        run(&q, 10)
    };
    let mut rng = Rng(42);
    let refused = |bytes: &[u8], what: &str| {
        let out = p.call(|a, c| {
            let mut s: fmi2FMUstate = null_mut();
            let r = unsafe {
                (a.de_serialize_fmu_state)(
                    c,
                    bytes.as_ptr() as *const fmi2Byte,
                    bytes.len(),
                    &mut s,
                )
            };
            assert!(
                s.is_null(),
                "{what}: a refused deserialisation returned a state"
            );
            r
        });
        let problems = p.problems(Some(fmi2Error), "fmi2DeSerializeFMUstate", &out);
        assert!(problems.is_empty(), "{what}: {}", problems.join("\n"));
    };
    // Random bytes of many lengths, with and without the magic header.
    for len in [0, 1, 7, 8, 9, 16, 64, 200, good.len(), 5000] {
        refused(&rng.bytes(len), &format!("{len} random bytes"));
        let mut b = rng.bytes(len.max(8));
        b[..8].copy_from_slice(b"HEVSIMFS");
        refused(&b, &format!("magic + {} random bytes", len.max(8) - 8));
    }
    // Every truncation, and trailing bytes.
    for n in 0..good.len() {
        refused(
            &good[..n],
            &format!("truncated to {n} of {} bytes", good.len()),
        );
    }
    let mut longer = good.clone();
    longer.push(0);
    refused(&longer, "one trailing byte");
    // A header from another FMU (GUID).
    let guid = plant().guid.as_bytes();
    let at = good.windows(guid.len()).position(|w| w == guid).unwrap();
    let mut other = good.clone();
    other[at + 1] ^= 0x01;
    refused(&other, "another GUID");
    // Header bytes (magic, GUID length, GUID, state code) corrupted one at a time.
    for i in 0..(at + guid.len() + 1) {
        let mut b = good.clone();
        b[i] ^= 0x5a;
        refused(&b, &format!("header byte {i} flipped"));
    }
    // Corrupt model bytes: deserialisation may accept them (the frame is intact) but fmi2SetFMUstate must then
    // either restore a working state or refuse, without a crash; the instance keeps working either way.
    let model_start = good
        .windows(9)
        .position(|w| w == b"{\"params\"")
        .unwrap_or(0);
    for k in 0..200 {
        let mut b = good.clone();
        let i = model_start + (rng.next_u64() as usize) % (good.len() - model_start);
        b[i] = rng.next_u64() as u8;
        let q = plant_at(30);
        let (s, st) = q.deserialize(&b);
        if s != fmi2OK {
            continue;
        }
        let out = q.call(|a, c| unsafe { (a.set_fmu_state)(c, st) });
        let problems = q.problems(None, "fmi2SetFMUstate", &out);
        assert!(problems.is_empty(), "case {k}: {}", problems.join("\n"));
        assert!(out.status == fmi2OK || out.status == fmi2Error);
        q.free_fmu_state(st);
        if out.status == fmi2Error && q.state() == StepComplete {
            // Refused: nothing changed, the run continues as if the call had not been made.
            assert_eq!(
                run(&q, 10),
                want,
                "case {k}: a refused fmi2SetFMUstate changed the instance"
            );
        }
    }
}

#[test]
fn a_refused_set_fmu_state_changes_nothing() {
    // BUG (fmu-plant restore_state): the plant overwrites its parameters with the saved ones before it rebuilds the
    // model from them; when the rebuild fails (parameters that are individually valid but inconsistent, e.g. saved
    // from an instance whose fmi2ExitInitializationMode failed) fmi2SetFMUstate returns fmi2Error, but the
    // instance now reports (and later rebuilds from) the saved parameters.
    let bad = instance_in(plant(), Error).unwrap();
    let (s, st) = bad.get_fmu_state();
    assert_eq!(s, fmi2OK);
    let bytes = bad.serialize(st).unwrap();
    bad.free_fmu_state(st);

    let q = plant_at(20);
    let soc_min = vr(Kind::Plant, "soc_min");
    assert_eq!(q.get_real(soc_min), (fmi2OK, 0.3));
    let (s, st) = q.deserialize(&bytes);
    assert_eq!(s, fmi2OK);
    let out = q.call(|a, c| unsafe { (a.set_fmu_state)(c, st) });
    q.free_fmu_state(st);
    assert!(q.problems(None, "fmi2SetFMUstate", &out).is_empty());
    if out.status == fmi2OK {
        // Restored completely: the saved state was the error state with the saved parameters.
        assert_eq!(q.state(), Error);
        assert_eq!(q.get_real(soc_min), (fmi2OK, 0.95));
    } else {
        assert_eq!(
            q.state(),
            StepComplete,
            "a refused fmi2SetFMUstate changed the state"
        );
        assert_eq!(
            q.get_real(soc_min),
            (fmi2OK, 0.3),
            "a refused fmi2SetFMUstate changed the parameters"
        );
    }
}

#[test]
fn a_state_saved_in_the_error_state_can_be_restored() {
    // BUG (fmu-plant restore_state): fmi2SetFMUstate is allowed in every state (FMI 2.0 section 4.2.4) and a state
    // fmi2GetFMUstate just returned must restore; the plant refuses a state whose parameters are inconsistent (it
    // rebuilds the model from them) although that is exactly the state it is in.
    let bad = instance_in(plant(), Error).unwrap();
    let (s, st) = bad.get_fmu_state();
    assert_eq!(s, fmi2OK);
    bad.expect(fmi2OK, "fmi2SetFMUstate", |a, c| unsafe {
        (a.set_fmu_state)(c, st)
    });
    assert_eq!(bad.state(), Error);
    bad.free_fmu_state(st);
}

#[test]
fn states_of_another_fmu_are_refused() {
    // BUG (export layer, entry.rs snapshot_ref / SNAPSHOT_MAGIC): an FMU state is recognised by a magic number that
    // is the same in every hevsim FMU, and `Snapshot` is not generic, so HevController takes a HevPlant FMU state
    // for one of its own: fmi2SerializedFMUstateSize and fmi2SerializeFMUstate return fmi2OK (a controller
    // that declares canGetAndSetFMUstate = false), and fmi2FreeFMUstate frees the plant's state from the
    // controller's code. Expected: fmi2Error, "not made by this FMU".
    let p = plant_at(3);
    let c = instance_in(controller(), StepComplete).unwrap();
    let (_, st) = p.get_fmu_state();
    let bytes = p.serialize(st).unwrap();
    let mut problems = Vec::new();
    let mut expect_error = |func: &str, out: Outcome| {
        if out.status != fmi2Error {
            problems.push(format!(
                "HevController {func} with a HevPlant FMU state returned {}",
                status_name(out.status)
            ));
        }
    };
    expect_error(
        "fmi2SetFMUstate",
        c.call(|a, cc| unsafe { (a.set_fmu_state)(cc, st) }),
    );
    let mut n = 0usize;
    expect_error(
        "fmi2SerializedFMUstateSize",
        c.call(|a, cc| unsafe { (a.serialized_fmu_state_size)(cc, st, &mut n) }),
    );
    let mut buf = vec![0u8; 1 << 16];
    expect_error(
        "fmi2SerializeFMUstate",
        c.call(|a, cc| unsafe {
            (a.serialize_fmu_state)(cc, st, buf.as_mut_ptr() as *mut fmi2Byte, buf.len())
        }),
    );
    let (s, cs) = c.deserialize(&bytes);
    assert_eq!(s, fmi2Error);
    assert!(cs.is_null());
    assert!(c.last_message().contains("GUID"), "{}", c.last_message());
    // Last: if the controller frees the plant's state, the plant must not free it again.
    let mut copy = st;
    let out = c.call(|a, cc| unsafe { (a.free_fmu_state)(cc, &mut copy) });
    let freed_by_the_controller = out.status == fmi2OK;
    expect_error("fmi2FreeFMUstate", out);
    if !freed_by_the_controller {
        assert_eq!(p.free_fmu_state(st), fmi2OK);
    }
    assert_eq!(c.state(), StepComplete);
    assert_eq!(c.step(0.0, 1.0), fmi2OK);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_controller_does_not_support_fmu_states() {
    for st in ALL_STATES {
        let Some(c) = instance_in(controller(), st) else {
            continue;
        };
        let out = c.expect(fmi2Error, "fmi2GetFMUstate", |a, cc| {
            let mut s: fmi2FMUstate = null_mut();
            let r = unsafe { (a.get_fmu_state)(cc, &mut s) };
            assert!(s.is_null());
            r
        });
        assert!(
            out.msgs[0].text.contains("does not support"),
            "{:?}",
            out.msgs
        );
        let mut g = garbage(5);
        let gp = g.as_mut_ptr() as fmi2FMUstate;
        let mut n = 0usize;
        unsafe {
            c.expect(fmi2Error, "fmi2SetFMUstate", |a, cc| {
                (a.set_fmu_state)(cc, null_mut())
            });
            c.expect(fmi2Error, "fmi2SetFMUstate", |a, cc| {
                (a.set_fmu_state)(cc, gp)
            });
            let mut s = gp;
            c.expect(fmi2Error, "fmi2FreeFMUstate", |a, cc| {
                (a.free_fmu_state)(cc, &mut s)
            });
            c.expect(fmi2Error, "fmi2SerializedFMUstateSize", |a, cc| {
                (a.serialized_fmu_state_size)(cc, gp, &mut n)
            });
            c.expect(fmi2Error, "fmi2SerializeFMUstate", |a, cc| {
                (a.serialize_fmu_state)(cc, gp, g.as_mut_ptr() as *mut fmi2Byte, 64)
            });
            let bytes = Rng(3).bytes(100);
            let mut s: fmi2FMUstate = null_mut();
            c.expect(fmi2Error, "fmi2DeSerializeFMUstate", |a, cc| {
                (a.de_serialize_fmu_state)(cc, bytes.as_ptr() as *const fmi2Byte, 100, &mut s)
            });
        }
        assert_eq!(c.state(), st);
    }
}
