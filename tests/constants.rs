//! calib keeps its own DW1000 constants so it depends on nothing in the simulator; they must
//! agree with radio-model's.

#[test]
fn calib_and_radio_model_agree_on_the_dw1000_counter() {
    assert_eq!(calib::dw1000::TICK_HZ, radio_model::TICK_HZ);
    assert_eq!(calib::dw1000::TICK_S, radio_model::TICK_S);
    assert_eq!(calib::dw1000::COUNTER_MODULUS, radio_model::COUNTER_MODULUS);
    for (a, b) in [(5u64, (1u64 << 40) - 5), (123, 456), (1 << 39, 0)] {
        assert_eq!(calib::dw1000::wrapping_delta(a, b), radio_model::wrapping_delta(a, b), "{a} - {b}");
    }
}
