# Word list for the synthetic performer's scripts (a small grammar in capture/sim/script.py).
det: [the, a, this, that, every, one, my, your, our, their]
adj: [quiet, bright, heavy, broken, yellow, careful, ancient, silver, hungry, gentle, sudden, frozen,
      narrow, smooth, bitter, clever, empty, golden, patient, rapid, wooden, purple, lonely, famous,
      curious, tired, simple, distant, proud, shallow, tiny, enormous, modern, rough, sweet, foolish]
noun: [captain, river, window, garden, teacher, village, machine, kitten, mountain, letter, doctor,
       bridge, forest, singer, pocket, engine, harbour, island, market, pilot, basket, rabbit, shadow,
       library, journey, farmer, bottle, mirror, camera, planet, ocean, violin, pebble, wagon, lantern,
       museum, tomato, bicycle, umbrella, elephant, whistle, castle, puzzle, feather, sailor, blanket]
verb_past: [found, carried, painted, opened, watched, followed, pushed, borrowed, noticed, visited,
            cleaned, fixed, dropped, lifted, chased, measured, answered, remembered, covered, packed,
            pulled, touched, wanted, reached, counted, mentioned, described, ignored, repaired, shared]
verb_intr: [laughed, waited, vanished, trembled, whispered, shouted, smiled, listened, wandered,
            hesitated, slept, travelled, arrived, returned, paused, danced, floated, shivered]
adv: [slowly, quickly, quietly, suddenly, happily, carefully, rarely, gently, loudly, barely, often,
      nearly, simply, truly, proudly, boldly, calmly, freely]
prep: [near, behind, under, above, beside, inside, across, beyond, through, around, without, before]
time: [yesterday, today, tonight, at dawn, in the morning, after lunch, every winter, last week,
       on Sunday, before midnight, in April, at noon]
name: [Anna, Peter, Maria, Thomas, Olivia, Samuel, Clara, Victor, Sophie, Martin, Laura, Oscar, Nina, Hugo]
question: [why, how, when, where]
