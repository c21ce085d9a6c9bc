//! The ChaCha8 key stream at one word position, one block at a time: the same bytes as
//! rand_chacha's `ChaCha8Rng` after `set_stream` and `set_word_pos`, without its four-block
//! buffer (Bernstein 2008, with his original 64-bit counter and 64-bit nonce).
//!
//! ```text
//! input(n) = σ₀ σ₁ σ₂ σ₃ | key₀ … key₇ | n mod 2³², n div 2³² | stream mod 2³², stream div 2³²
//! block(n) = input(n) + (diagonal round ∘ column round)⁴(input(n))      (16 words, mod 2³²)
//! word w   = word w mod 16 of block(⌊w/16⌋ mod 2⁶⁴), as little-endian bytes
//! ```
//!
//! A generator is seeded from 32 bytes of the key stream a few times per transmitting slot;
//! rand_chacha computes four blocks (256 bytes) for them and sets up its buffer each time,
//! this computes the one block they lie in (two if they straddle a block boundary).

/// "expand 32-byte k", the first row of every block.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// ChaCha8: 8 rounds, i.e. 4 double rounds (a column round, then a diagonal round).
const DOUBLE_ROUNDS: usize = 4;

/// 32-bit words per block.
const BLOCK_WORDS: usize = 16;

/// 32-bit words read: the 256 bits that seed a generator.
const SEED_WORDS: usize = 8;

/// The 32 bytes at 32-bit word `word_pos` of stream `stream` of the ChaCha8 key stream with
/// key `key`: bit for bit what `ChaCha8Rng::from_seed(key)`, `set_stream(stream)`,
/// `set_word_pos(word_pos)` and a 32-byte `fill_bytes` give. As there, the position is
/// taken modulo 2⁶⁸ words (the block counter is 64 bits) and the counter wraps within its
/// own two words, never into the stream's.
pub(crate) fn key_stream_bytes(key: &[u8; 32], stream: u64, word_pos: u128) -> [u8; 32] {
    let key = key_words(key);
    // The truncation is rand_chacha's: its `set_word_pos` keeps the low 64 bits of the block.
    let block_number = (word_pos / BLOCK_WORDS as u128) as u64;
    let offset = (word_pos % BLOCK_WORDS as u128) as usize;
    let first = block(&key, block_number, stream);
    let mut words = [0u32; SEED_WORDS];
    if offset <= BLOCK_WORDS - SEED_WORDS {
        words.copy_from_slice(&first[offset..offset + SEED_WORDS]);
    } else {
        let (head, tail) = words.split_at_mut(BLOCK_WORDS - offset);
        head.copy_from_slice(&first[offset..]);
        tail.copy_from_slice(&block(&key, block_number.wrapping_add(1), stream)[..tail.len()]);
    }
    let mut bytes = [0u8; 4 * SEED_WORDS];
    for (chunk, word) in bytes.chunks_exact_mut(4).zip(words) {
        chunk.copy_from_slice(&word.to_le_bytes());
    }
    bytes
}

/// The key's eight little-endian words (rows 1 and 2 of the input).
fn key_words(key: &[u8; 32]) -> [u32; 8] {
    let mut words = [0u32; 8];
    for (word, chunk) in words.iter_mut().zip(key.chunks_exact(4)) {
        *word = u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
    }
    words
}

/// Block `counter` of stream `stream`: the input after 8 rounds, plus the input.
fn block(key: &[u32; 8], counter: u64, stream: u64) -> [u32; 16] {
    let input = [
        SIGMA[0],
        SIGMA[1],
        SIGMA[2],
        SIGMA[3],
        key[0],
        key[1],
        key[2],
        key[3],
        key[4],
        key[5],
        key[6],
        key[7],
        counter as u32,
        (counter >> 32) as u32,
        stream as u32,
        (stream >> 32) as u32,
    ];
    let mut x = input;
    for _ in 0..DOUBLE_ROUNDS {
        quarter_round(&mut x, 0, 4, 8, 12);
        quarter_round(&mut x, 1, 5, 9, 13);
        quarter_round(&mut x, 2, 6, 10, 14);
        quarter_round(&mut x, 3, 7, 11, 15);
        quarter_round(&mut x, 0, 5, 10, 15);
        quarter_round(&mut x, 1, 6, 11, 12);
        quarter_round(&mut x, 2, 7, 8, 13);
        quarter_round(&mut x, 3, 4, 9, 14);
    }
    for (word, start) in x.iter_mut().zip(input) {
        *word = word.wrapping_add(start);
    }
    x
}

/// ChaCha's quarter round on words a, b, c, d of the state.
#[inline(always)]
fn quarter_round(x: &mut [u32; 16], a: usize, b: usize, c: usize, d: usize) {
    x[a] = x[a].wrapping_add(x[b]);
    x[d] = (x[d] ^ x[a]).rotate_left(16);
    x[c] = x[c].wrapping_add(x[d]);
    x[b] = (x[b] ^ x[c]).rotate_left(12);
    x[a] = x[a].wrapping_add(x[b]);
    x[d] = (x[d] ^ x[a]).rotate_left(8);
    x[c] = x[c].wrapping_add(x[d]);
    x[b] = (x[b] ^ x[c]).rotate_left(7);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// rand_chacha's bytes at the same place, the reference.
    fn rand_chacha_bytes(key: [u8; 32], stream: u64, word_pos: u128) -> [u8; 32] {
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(stream);
        rng.set_word_pos(word_pos);
        let mut bytes = [0u8; 32];
        rng.fill_bytes(&mut bytes);
        bytes
    }

    fn hex(digits: &str) -> Vec<u8> {
        (0..digits.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&digits[i..i + 2], 16).unwrap())
            .collect()
    }

    /// The 8-round, 256-bit-key cases of draft-strombergson-chacha-test-vectors-01 (TC1 all
    /// zero, TC3 one nonce bit, TC7 sequence patterns, TC8 random): key, 64-bit nonce (the
    /// stream, little-endian), and the first two blocks of key stream.
    const DRAFT_VECTORS: [(&str, &str, &str); 4] = [
        (
            "0000000000000000000000000000000000000000000000000000000000000000",
            "0000000000000000",
            "3e00ef2f895f40d67f5bb8e81f09a5a12c840ec3ce9a7f3b181be188ef711a1e\
             984ce172b9216f419f445367456d5619314a42a3da86b001387bfdb80e0cfe42\
             d2aefa0deaa5c151bf0adb6c01f2a5adc0fd581259f9a2aadcf20f8fd566a26b\
             5032ec38bbc5da98ee0c6f568b872a65a08abf251deb21bb4b56e5d8821e68aa",
        ),
        (
            "0000000000000000000000000000000000000000000000000000000000000000",
            "0100000000000000",
            "2b8f4bb3798306ca5130d47c4f8d4ed13aa0edccc1be6942090faeeca0d7599b\
             7ff0fe616bb25aa0153ad6fdc88b954903c22426d478b97b22b8f9b1db00cf06\
             470bdffbc488a8b7c701ebf4061d75c5969186497c95367809afa80bd843b040\
             a79abc6e73a91757f1db73c8eacfa543b38f289d065ab2f3032d377b8c37fe46",
        ),
        (
            "00112233445566778899aabbccddeeffffeeddccbbaa99887766554433221100",
            "0f1e2d3c4b596877",
            "60fdedbd1a280cb741d0593b6ea0309010acf18e1471f68968f4c9e311dca149\
             b8e027b47c81e0353db013891aa5f68ea3b13dd2f3b8dd0873bf3746e7d6c567\
             fe882395601ce8aded444867fe62ed8741420002e5d28bb573113a418c1f4008\
             e954c188f38ec4f26bb8555e2b7c92bf4380e2ea9e553187fdd42821794416de",
        ),
        (
            "c46ec1b18ce8a878725a37e780dfb7351f68ed2e194c79fbc6aebee1a667975d",
            "1ada31d5cf688221",
            "838751b42d8ddd8a3d77f48825a2ba752cf4047cb308a5978ef274973be374c9\
             6ad848065871417b08f034e681fe46a93f7d5c61d1306614d4aaf257a7cff08b\
             16f2fda170cc18a4b58a2667ed962774af792a6e7f3c77992540711a7a136d7e\
             8a2f8d3f93816709d45a3fa5f8ce72fde15be7b841acba3a2abd557228d9fe4f",
        ),
    ];

    /// The published vectors, read at every word of their two blocks that leaves 32 bytes:
    /// aligned, unaligned, and straddling into the second block. rand_chacha agrees too, so
    /// the stream is its nonce, little-endian.
    #[test]
    fn the_draft_vectors_at_every_word() {
        for (key, nonce, stream_bytes) in DRAFT_VECTORS {
            let key: [u8; 32] = hex(key).try_into().unwrap();
            let stream = u64::from_le_bytes(hex(nonce).try_into().unwrap());
            let expected = hex(stream_bytes);
            for word in 0..=(expected.len() - 32) / 4 {
                let at = &expected[4 * word..4 * word + 32];
                let word = word as u128;
                assert_eq!(key_stream_bytes(&key, stream, word), at, "word {word}");
                assert_eq!(rand_chacha_bytes(key, stream, word), at, "word {word}");
            }
        }
    }

    /// Every offset within a block, at block counters near both ends of the 64-bit range
    /// (the last ones wrap to block 0 of the same stream) and at the simulator's positions.
    #[test]
    fn every_offset_and_the_counter_ends_match_rand_chacha() {
        let key: [u8; 32] = core::array::from_fn(|i| (i as u8).wrapping_mul(37) ^ 0x5a);
        let blocks = [0, 1, 3, 4, 5, 1 << 16, 7 << 16, 1 << 32, u64::MAX - 4]
            .into_iter()
            .chain(u64::MAX - 3..=u64::MAX);
        for block in blocks {
            for offset in 0..16 {
                for stream in [0, 2, 1 << 32 | 3, u64::MAX] {
                    let word = u128::from(block) * 16 + offset;
                    assert_eq!(
                        key_stream_bytes(&key, stream, word),
                        rand_chacha_bytes(key, stream, word),
                        "block {block}, offset {offset}, stream {stream}"
                    );
                }
            }
        }
    }

    /// A word position of 2⁶⁸ or beyond is taken modulo 2⁶⁸, as rand_chacha takes it.
    #[test]
    fn positions_beyond_the_counter_wrap_as_in_rand_chacha() {
        let key = [7u8; 32];
        for word in [1u128 << 68, (1 << 68) + 13, (1 << 84) - 3, u128::MAX] {
            assert_eq!(
                key_stream_bytes(&key, 9, word),
                rand_chacha_bytes(key, 9, word),
                "word {word}"
            );
        }
    }

    /// A word position in the first, straddled or last block, or anywhere.
    fn word_positions() -> impl Strategy<Value = u128> {
        prop_oneof![
            0..64u128,
            (u64::MAX - 2..=u64::MAX, 0..16u128).prop_map(|(b, o)| u128::from(b) * 16 + o),
            (any::<u64>(), 0..16u128).prop_map(|(b, o)| u128::from(b) * 16 + o),
            any::<u64>().prop_map(|position| u128::from(position) << 20),
            any::<u128>(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Random keys, streams and positions give rand_chacha's bytes.
        #[test]
        fn random_keys_streams_and_positions_match_rand_chacha(
            key in any::<[u8; 32]>(),
            stream in any::<u64>(),
            word in word_positions(),
        ) {
            prop_assert_eq!(key_stream_bytes(&key, stream, word), rand_chacha_bytes(key, stream, word));
        }
    }
}
