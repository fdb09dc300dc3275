# Activity library of the routine generator (format initiative_activities, version 1).
#
# Edit or extend it, then pass it with `initiative data generate --library FILE`. Everything the
# generator knows about homes and routines is here; the code only interprets it.
#
# home.rooms        room classes: how many (count, or prob for an optional room) and the furniture
#                   each holds ({class: n} or {class: [min, max]}); `on: {sink: kitchen_counter}`
#                   nests furniture on furniture.
# home.ensure       furniture classes every home has, with the room class to add them to.
# objects           movable object classes: `home` = where it is kept (furniture or room classes,
#                   first that exists in the home, the household picks among those present);
#                   `dish`: washed up after a meal; `container`: other objects may be put into it
#                   (a container is never put into another object); `copies`: [min, max] of them.
# activities        what a person does. A scheduled activity has start ("HH:MM") and sd (minutes),
#                   or `occurrences` (several per day, each {start, sd, prob}); prob (chance per day);
#                   duration [min, max] minutes; `weekend:` overrides any of those on days 6 and 7
#                   of the week; `away: true` means the person is out (other activities that would
#                   overlap it are dropped). Its script is `parts` (each {prob, variants}) or
#                   `variants` (one part) or `steps` (one variant). A variant is {name, weight, steps}.
#                   A step is {at, obj, to[, prob]}: `at` minutes after the start, or "end" / "end-N";
#                   `obj` an object class or alternatives "mug|cup" (the same token in one activity
#                   names the same object); `to` a furniture or room class (alternatives allowed),
#                   `home` (where the object is kept) or "@TOKEN" (into the object bound to TOKEN,
#                   which must be a container). {at, dishes: DEST} moves every dish the parent meal
#                   left out (in a follow-up); {at, leftovers: DEST} every object the parent moved and
#                   left out of its place (a tidy-up). `then:` follow-ups [{activity, delay: [min, max], prob}].
#                   `follow_up: true` marks an activity that only runs after another.
# person            how a household's person picks activities: `always`, then `choose` groups
#                   ({from: [...], n: k or [min, max][, weights]}); `filler` activities are added or removed
#                   (in a random order) until the expected moves per day reach a target drawn from
#                   `moves_per_day` (HOMER+'s range); `first_move_share` (optional) is the share of moves that
#                   are an object's first of the day that each person's reuse habit is calibrated to.
# one_off           occasional moves outside any activity: per-day rate, chance of being put back.

format: initiative_activities
version: 1

home:
  rooms:
    kitchen:      {count: 1, furniture: {cupboard: [1, 3], kitchen_counter: [2, 3], sink: 1, stove: 1, fridge: 1,
                                         kitchen_cabinet: [1, 2], microwave: [0, 1], coffee_maker: [0, 1],
                                         dishwasher: [0, 1], toaster: [0, 1], table: [0, 1]},
                   on: {sink: kitchen_counter, microwave: kitchen_counter, coffee_maker: kitchen_counter,
                        toaster: kitchen_counter}}
    dining_room:  {prob: 0.6, furniture: {table: 1, chair: [2, 6], sideboard: [0, 1], bookshelf: [0, 1]}}
    living_room:  {count: 1, furniture: {sofa: [1, 2], tvstand: 1, coffee_table: [0, 1], bookshelf: [0, 2],
                                         armchair: [0, 2], side_table: [0, 1]}}
    bedroom:      {count: [1, 3], furniture: {bed: 1, dresser: [0, 1], nightstand: [0, 2], wardrobe: [0, 1],
                                              chair: [0, 1], bookshelf: [0, 1]}}
    bathroom:     {count: [1, 2], furniture: {bathroom_cabinet: 1, bathroom_counter: 1, bathtub: [0, 1],
                                              towel_rack: [0, 1]}}
    home_office:  {prob: 0.6, furniture: {desk: 1, chair: [1, 2], bookshelf: [0, 2], filing_cabinet: [0, 1],
                                          sofa: [0, 1]}}
    hallway:      {prob: 0.5, furniture: {coat_rack: [0, 1], shoe_rack: [0, 1], side_table: [0, 1]}}
    laundry_room: {prob: 0.4, furniture: {washing_machine: 1, dryer: [0, 1], shelf: [0, 1]}}
    outside:      {count: 1, furniture: {}}
  ensure:
    table: kitchen
    desk: living_room
    dresser: bedroom
    washing_machine: bathroom
    bookshelf: living_room

objects:
  # tableware and cookware (dishes go to the sink after a meal, then back home)
  bowl:           {home: [cupboard, kitchen_cabinet], dish: true, container: true, copies: [1, 2]}
  plate:          {home: [cupboard, kitchen_cabinet], dish: true, copies: [2, 3]}
  mug:            {home: [cupboard, kitchen_cabinet], dish: true, copies: [1, 2]}
  cup:            {home: [cupboard, kitchen_cabinet], dish: true}
  coffee_cup:     {home: [cupboard, kitchen_cabinet], dish: true}
  drinking_glass: {home: [cupboard, kitchen_cabinet], dish: true}
  wine_glass:     {home: [cupboard, sideboard], dish: true}
  spoon:          {home: [cupboard, kitchen_cabinet], dish: true, copies: [1, 2]}
  fork:           {home: [cupboard, kitchen_cabinet], dish: true, copies: [1, 2]}
  knife:          {home: [kitchen_cabinet, cupboard], dish: true, copies: [1, 2]}
  cookingpot:     {home: [kitchen_cabinet, cupboard], dish: true, container: true}
  fryingpan:      {home: [kitchen_cabinet, cupboard], dish: true}
  cutting_board:  {home: [kitchen_counter], container: true}
  # food and drink
  food_cereal:    {home: [cupboard]}
  food_oatmeal:   {home: [cupboard]}
  milk:           {home: [fridge]}
  juice:          {home: [fridge, cupboard]}
  coffee:         {home: [cupboard]}
  ground_coffee:  {home: [cupboard]}
  coffee_filter:  {home: [cupboard, kitchen_cabinet]}
  tea:            {home: [cupboard]}
  food_bread:     {home: [kitchen_counter]}
  food_cheese:    {home: [fridge]}
  food_jam:       {home: [fridge]}
  food_peanut_butter: {home: [cupboard]}
  food_butter:    {home: [fridge]}
  food_egg:       {home: [fridge]}
  food_chicken:   {home: [fridge]}
  food_vegetable: {home: [fridge]}
  food_rice:      {home: [cupboard]}
  dry_pasta:      {home: [cupboard]}
  oil:            {home: [cupboard]}
  food_apple:     {home: [kitchen_counter, table]}
  food_donut:     {home: [kitchen_counter]}
  wine:           {home: [sideboard, cupboard, table]}
  painkillers:    {home: [bathroom_cabinet, kitchen_cabinet]}
  vitamins:       {home: [kitchen_cabinet, cupboard]}
  trashbag:       {home: [kitchen_cabinet], container: true}
  # leisure and work
  remote_control: {home: [tvstand, coffee_table]}
  book:           {home: [bookshelf], copies: [1, 2]}
  magazine:       {home: [coffee_table, side_table, bookshelf]}
  cd:             {home: [tvstand, bookshelf]}
  cd_player:      {home: [tvstand, bookshelf], container: true}
  radio:          {home: [tvstand, kitchen_counter, bookshelf]}
  chessboard:     {home: [bookshelf, sideboard]}
  deck_of_cards:  {home: [bookshelf, sideboard, dresser]}
  headset:        {home: [filing_cabinet, desk]}
  laptop:         {home: [desk, bookshelf]}
  notebook:       {home: [filing_cabinet, desk]}
  pen:            {home: [desk]}
  instrument_guitar: {home: [home_office, living_room]}
  knitting_yarn:  {home: [side_table, dresser, bookshelf]}
  jigsaw_puzzle:  {home: [bookshelf, sideboard]}
  yoga_mat:       {home: [wardrobe, bedroom]}
  dumbbells:      {home: [bedroom, wardrobe]}
  watering_can:   {home: [kitchen_cabinet, laundry_room]}
  pet_food:       {home: [kitchen_cabinet]}
  pet_bowl:       {home: [kitchen], container: true}
  # personal care and clothes
  tooth_paste:    {home: [bathroom_counter]}
  toothbrush:     {home: [bathroom_counter]}
  hairbrush:      {home: [bathroom_cabinet]}
  hairdryer:      {home: [bathroom_cabinet]}
  razor:          {home: [bathroom_cabinet]}
  shaving_cream:  {home: [bathroom_cabinet]}
  towel:          {home: [towel_rack, bathroom_cabinet]}
  glasses:        {home: [nightstand, dresser]}
  clothes_jacket: {home: [coat_rack, wardrobe, dresser]}
  clothes_shirt:  {home: [wardrobe, dresser]}
  shoes:          {home: [shoe_rack, wardrobe]}
  keys:           {home: [side_table, coat_rack, kitchen_counter]}
  backpack:       {home: [hallway, bedroom], container: true}
  lunch_box:      {home: [cupboard, kitchen_cabinet]}
  laundry_basket: {home: [bathroom, bedroom], container: true}
  laundry_detergent: {home: [shelf, kitchen_cabinet]}
  # cleaning and errands
  vacuum_cleaner: {home: [kitchen_cabinet, laundry_room]}
  cleaning_solution: {home: [kitchen_cabinet]}
  washcloth:      {home: [kitchen_cabinet]}
  mail:           {home: [outside]}
  groceries:      {home: [outside]}

activities:
  brushing_teeth:
    occurrences: [{start: "06:40", sd: 15, prob: 0.98}, {start: "21:40", sd: 25, prob: 0.5}]
    weekend: {occurrences: [{start: "08:10", sd: 30, prob: 0.95}, {start: "22:10", sd: 30, prob: 0.5}]}
    duration: [3, 6]
    steps:
      - {at: 0, obj: tooth_paste, to: bathroom_counter|bathroom_cabinet|sink}
      - {at: end, obj: tooth_paste, to: home, prob: 0.4}
      - {at: 0, obj: toothbrush, to: bathroom_counter|sink, prob: 0.3}
  showering:
    start: "06:55"
    sd: 15
    prob: 0.9
    weekend: {start: "08:30", sd: 35, prob: 0.8}
    duration: [12, 25]
    variants:
      - {name: quick, weight: 2, steps: [{at: 0, obj: towel, to: bathtub|bathroom_counter|bathroom}, {at: end, obj: towel, to: home, prob: 0.7}]}
      - name: hair
        weight: 1
        steps:
          - {at: 0, obj: towel, to: bathtub|bathroom_counter|bathroom}
          - {at: end-5, obj: hairbrush, to: bathroom_counter}
          - {at: end-5, obj: hairdryer, to: bathroom_counter}
          - {at: end, obj: hairbrush, to: home}
          - {at: end, obj: hairdryer, to: home}
          - {at: end, obj: towel, to: home, prob: 0.7}
  shaving:
    start: "07:10"
    sd: 15
    prob: 0.5
    weekend: {prob: 0.2, start: "09:00", sd: 40}
    duration: [5, 12]
    steps:
      - {at: 0, obj: razor, to: bathroom_counter}
      - {at: 0, obj: shaving_cream, to: bathroom_counter}
      - {at: end, obj: razor, to: home}
      - {at: end, obj: shaving_cream, to: home}
  getting_dressed:
    start: "07:20"
    sd: 15
    prob: 0.8
    weekend: {start: "09:20", sd: 40, prob: 0.6}
    duration: [5, 10]
    steps:
      - {at: 0, obj: clothes_shirt, to: bed|dresser, prob: 0.7}
      - {at: end, obj: clothes_shirt, to: "@laundry_basket|bed", prob: 0.5}
      - {at: 2, obj: glasses, to: dresser|bathroom_counter, prob: 0.3}
  breakfast:
    start: "07:40"
    sd: 15
    prob: 0.97
    weekend: {start: "09:00", sd: 30}
    duration: [25, 45]
    parts:
      - prob: 1.0
        variants:
          - name: cereal
            weight: 3
            steps:
              - {at: 0, obj: bowl, to: table}
              - {at: 1, obj: food_cereal|food_oatmeal, to: table}
              - {at: 2, obj: milk, to: table}
              - {at: 10, obj: spoon, to: "@bowl"}
              - {at: 21, obj: food_cereal|food_oatmeal, to: home}
              - {at: end-3, obj: milk, to: home}
          - name: toast
            weight: 2
            steps:
              - {at: 0, obj: plate, to: kitchen_counter}
              - {at: 0, obj: food_bread, to: toaster|kitchen_counter}
              - {at: 2, obj: food_butter|food_jam|food_peanut_butter, to: kitchen_counter|table}
              - {at: 3, obj: knife, to: kitchen_counter}
              - {at: 11, obj: plate, to: table}
              - {at: 21, obj: food_bread, to: home, prob: 0.5}
              - {at: 13, obj: knife, to: table|sink}
              - {at: end-3, obj: food_butter|food_jam|food_peanut_butter, to: home}
          - name: eggs
            weight: 1
            steps:
              - {at: 0, obj: fryingpan, to: stove}
              - {at: 1, obj: food_egg, to: kitchen_counter}
              - {at: 1, obj: oil, to: kitchen_counter}
              - {at: 2, obj: plate, to: kitchen_counter}
              - {at: 21, obj: food_egg, to: home}
              - {at: 21, obj: oil, to: home, prob: 0.5}
              - {at: 12, obj: plate, to: table}
              - {at: 12, obj: fork, to: table}
              - {at: 13, obj: fryingpan, to: sink}
      - prob: 0.85
        variants:
          - name: coffee
            weight: 3
            steps:
              - {at: 0, obj: mug|coffee_cup, to: coffee_maker|kitchen_counter}
              - {at: 0, obj: coffee_filter, to: coffee_maker|kitchen_counter}
              - {at: 1, obj: ground_coffee|coffee, to: kitchen_counter}
              - {at: 20, obj: ground_coffee|coffee, to: home}
              - {at: 11, obj: mug|coffee_cup, to: table}
              - {at: 12, obj: coffee_filter, to: "sink|@trashbag"}
          - name: tea
            weight: 1
            steps:
              - {at: 0, obj: mug|cup, to: table}
              - {at: 0, obj: tea, to: kitchen_counter}
              - {at: 20, obj: tea, to: home}
          - name: juice
            weight: 1
            steps:
              - {at: 2, obj: cup|drinking_glass, to: table}
              - {at: 2, obj: juice, to: table}
              - {at: end-8, obj: juice, to: home}
    then: [{activity: wash_dishes_breakfast, delay: [0, 15], prob: 0.9}]
  wash_dishes_breakfast:
    follow_up: true
    duration: [8, 16]
    steps:
      - {at: 0, dishes: sink}
      - {at: end, dishes: home}
  lunch:
    start: "12:15"
    sd: 15
    prob: 0.92
    weekend: {start: "12:45", sd: 30}
    duration: [25, 40]
    variants:
      - name: sandwich
        weight: 3
        steps:
          - {at: 0, obj: plate, to: kitchen_counter}
          - {at: 0, obj: food_bread, to: kitchen_counter}
          - {at: 1, obj: food_cheese, to: "kitchen_counter|@cutting_board"}
          - {at: 1, obj: cutting_board, to: kitchen_counter, prob: 0.4}
          - {at: 2, obj: knife, to: kitchen_counter}
          - {at: 11, obj: plate, to: table}
          - {at: 21, obj: food_cheese, to: home}
          - {at: 21, obj: food_bread, to: home, prob: 0.5}
          - {at: 12, obj: knife, to: sink}
          - {at: 13, obj: cutting_board, to: sink|home}
      - name: salad
        weight: 1
        steps:
          - {at: 0, obj: bowl, to: table}
          - {at: 0, obj: food_vegetable, to: kitchen_counter}
          - {at: 1, obj: knife, to: kitchen_counter}
          - {at: 21, obj: food_vegetable, to: home}
          - {at: 11, obj: fork, to: table}
          - {at: 12, obj: knife, to: sink}
      - name: leftovers
        weight: 1
        steps:
          - {at: 0, obj: plate, to: microwave|kitchen_counter}
          - {at: 1, obj: food_chicken|food_rice, to: kitchen_counter}
          - {at: 20, obj: food_chicken|food_rice, to: home}
          - {at: 11, obj: plate, to: table}
          - {at: 11, obj: fork, to: table}
    then: [{activity: wash_dishes_lunch, delay: [0, 15], prob: 0.85}]
  wash_dishes_lunch:
    follow_up: true
    duration: [6, 14]
    steps:
      - {at: 0, dishes: sink}
      - {at: end, dishes: home}
  dinner:
    start: "18:30"
    sd: 20
    prob: 0.95
    weekend: {start: "19:00", sd: 30}
    duration: [40, 70]
    parts:
      - prob: 1.0
        variants:
          - name: pasta
            weight: 3
            steps:
              - {at: 0, obj: cookingpot, to: stove}
              - {at: 0, obj: dry_pasta, to: kitchen_counter}
              - {at: 1, obj: fryingpan, to: stove}
              - {at: 1, obj: oil, to: kitchen_counter}
              - {at: 2, obj: plate, to: kitchen_counter}
              - {at: 10, obj: food_chicken|food_vegetable, to: kitchen_counter}
              - {at: 21, obj: dry_pasta, to: home}
              - {at: 21, obj: oil, to: home, prob: 0.5}
              - {at: 31, obj: food_chicken|food_vegetable, to: home}
              - {at: 25, obj: cookingpot, to: table}
              - {at: 25, obj: fryingpan, to: table}
              - {at: 25, obj: plate, to: table}
              - {at: 26, obj: fork, to: table}
              - {at: 26, obj: spoon, to: "@cookingpot"}
              - {at: end-2, obj: spoon, to: sink}
          - name: rice
            weight: 2
            steps:
              - {at: 0, obj: cookingpot, to: stove}
              - {at: 0, obj: food_rice, to: kitchen_counter}
              - {at: 2, obj: food_vegetable|food_chicken, to: kitchen_counter}
              - {at: 2, obj: cutting_board, to: kitchen_counter, prob: 0.5}
              - {at: 3, obj: knife, to: kitchen_counter}
              - {at: 21, obj: food_rice, to: home}
              - {at: 22, obj: food_vegetable|food_chicken, to: home}
              - {at: 13, obj: knife, to: sink}
              - {at: 14, obj: cutting_board, to: sink|home}
              - {at: 22, obj: plate|bowl, to: kitchen_counter}
              - {at: 31, obj: plate|bowl, to: table}
              - {at: 31, obj: cookingpot, to: table}
              - {at: 32, obj: fork|spoon, to: table}
          - name: fried
            weight: 1
            steps:
              - {at: 0, obj: fryingpan, to: stove}
              - {at: 0, obj: oil, to: kitchen_counter}
              - {at: 1, obj: food_chicken|food_egg, to: kitchen_counter}
              - {at: 2, obj: plate, to: kitchen_counter}
              - {at: 21, obj: oil, to: home, prob: 0.5}
              - {at: 21, obj: food_chicken|food_egg, to: home}
              - {at: 20, obj: plate, to: table}
              - {at: 20, obj: fork, to: table}
              - {at: 21, obj: knife, to: table}
              - {at: 22, obj: fryingpan, to: sink}
      - prob: 0.25
        variants:
          - name: wine
            weight: 1
            steps:
              - {at: 24, obj: wine_glass, to: table}
              - {at: 24, obj: wine, to: table}
              - {at: end, obj: wine, to: home, prob: 0.7}
    then: [{activity: wash_dishes_dinner, delay: [0, 40], prob: 0.9}]
  wash_dishes_dinner:
    follow_up: true
    duration: [10, 35]
    steps:
      - {at: 0, dishes: sink}
      - {at: end, dishes: home}
  snack:
    start: "15:30"
    sd: 40
    prob: 0.5
    duration: [5, 15]
    variants:
      - {name: apple, weight: 2, steps: [{at: 0, obj: food_apple, to: table|coffee_table|desk}, {at: end, obj: food_apple, to: "@trashbag|home"}]}
      - {name: donut, weight: 1, steps: [{at: 0, obj: food_donut, to: table|coffee_table|kitchen_counter}, {at: end, obj: food_donut, to: "@trashbag"}]}
  afternoon_coffee:
    start: "15:00"
    sd: 30
    prob: 0.6
    duration: [25, 45]
    steps:
      - {at: 0, obj: mug|coffee_cup|cup, to: coffee_maker|kitchen_counter}
      - {at: 0, obj: coffee|ground_coffee, to: kitchen_counter}
      - {at: 10, obj: mug|coffee_cup|cup, to: desk|coffee_table|table}
      - {at: 20, obj: coffee|ground_coffee, to: home}
      - {at: end, obj: mug|coffee_cup|cup, to: sink, prob: 0.8}
  taking_medication:
    start: "08:30"
    sd: 20
    prob: 0.85
    duration: [2, 5]
    steps:
      - {at: 0, obj: painkillers|vitamins, to: kitchen_counter|table}
      - {at: 0, obj: drinking_glass|cup, to: kitchen_counter, prob: 0.5}
      - {at: end, obj: painkillers|vitamins, to: home}
      - {at: end, obj: drinking_glass|cup, to: sink, prob: 0.5}
  computer_work:
    start: "09:30"
    sd: 20
    prob: 0.92
    weekend: {prob: 0.15, start: "11:00", sd: 60}
    duration: [90, 180]
    steps:
      - {at: 0, obj: laptop, to: desk|table, prob: 0.7}
      - {at: 0, obj: notebook, to: desk|table}
      - {at: 1, obj: pen, to: desk|table, prob: 0.6}
      - {at: 2, obj: headset, to: desk, prob: 0.5}
      - {at: end, obj: headset, to: home, prob: 0.9}
      - {at: end, obj: notebook, to: home}
      - {at: end, obj: pen, to: home, prob: 0.6}
      - {at: end, obj: laptop, to: home, prob: 0.8}
  afternoon_work:
    start: "13:30"
    sd: 20
    prob: 0.8
    weekend: {prob: 0.0}
    duration: [90, 180]
    steps:
      - {at: 0, obj: laptop, to: desk|table, prob: 0.7}
      - {at: 0, obj: notebook, to: desk|table}
      - {at: 2, obj: headset, to: desk, prob: 0.4}
      - {at: end, obj: headset, to: home, prob: 0.9}
      - {at: end, obj: notebook, to: home}
      - {at: end, obj: laptop, to: home, prob: 0.8}
  commute:
    away: true
    start: "08:15"
    sd: 15
    prob: 0.95
    weekend: {prob: 0.0}
    duration: [480, 570]
    steps:
      - {at: 0, obj: clothes_jacket, to: outside}
      - {at: 0, obj: keys, to: outside}
      - {at: 0, obj: backpack, to: outside}
      - {at: end, obj: clothes_jacket, to: chair|sofa|home}
      - {at: end, obj: keys, to: kitchen_counter|table|home}
      - {at: end, obj: mail, to: kitchen_counter|table|side_table, prob: 0.4}
      - {at: end, obj: groceries, to: kitchen_counter, prob: 0.25}
    then: [{activity: unpacking, delay: [0, 10], prob: 0.95}, {activity: tidy_up, delay: [60, 200], prob: 0.5}]
  tidy_up:
    follow_up: true
    duration: [5, 15]
    steps:
      - {at: 0, leftovers: home}
  packing_lunch:
    start: "07:50"
    sd: 10
    prob: 0.9
    weekend: {prob: 0.0}
    duration: [20, 30]
    steps:
      - {at: 0, obj: lunch_box, to: kitchen_counter}
      - {at: 0, obj: food_bread, to: kitchen_counter}
      - {at: 1, obj: food_cheese|food_vegetable, to: kitchen_counter}
      - {at: 2, obj: knife, to: kitchen_counter}
      - {at: 6, obj: food_apple, to: "@backpack", prob: 0.5}
      - {at: end, obj: food_bread, to: home, prob: 0.5}
      - {at: end, obj: food_cheese|food_vegetable, to: home}
      - {at: end, obj: knife, to: sink}
      - {at: end, obj: lunch_box, to: "@backpack|kitchen_counter"}
  unpacking:
    follow_up: true
    duration: [5, 15]
    steps:
      - {at: 0, obj: lunch_box, to: sink}
      - {at: 0, obj: backpack, to: home|chair|bed}
      - {at: end, obj: lunch_box, to: home}
      - {at: end, obj: knife, to: home, prob: 0.7}
  watching_tv:
    occurrences: [{start: "07:10", sd: 15, prob: 0.4}, {start: "13:30", sd: 40, prob: 0.4}, {start: "20:30", sd: 40, prob: 0.9}]
    duration: [40, 90]
    steps:
      - {at: 0, obj: remote_control, to: sofa|armchair|coffee_table}
      - {at: end, obj: remote_control, to: home, prob: 0.8}
  reading:
    occurrences: [{start: "15:30", sd: 40, prob: 0.6}, {start: "21:30", sd: 30, prob: 0.5}]
    duration: [15, 45]
    steps:
      - {at: 0, obj: book|magazine, to: sofa|armchair|chair|bed}
      - {at: 0, obj: glasses, to: side_table|nightstand|coffee_table, prob: 0.3}
      - {at: end, obj: book|magazine, to: home|nightstand|coffee_table}
      - {at: end, obj: glasses, to: home, prob: 0.3}
  listening_to_music:
    start: "14:30"
    sd: 40
    prob: 0.6
    duration: [15, 40]
    variants:
      - {name: cd, weight: 2, steps: [{at: 0, obj: cd, to: "@cd_player"}, {at: end, obj: cd, to: home|table}]}
      - {name: radio, weight: 1, steps: [{at: 0, obj: radio, to: kitchen|living_room|table}, {at: end, obj: radio, to: home, prob: 0.5}]}
  playing_music:
    start: "16:30"
    sd: 40
    prob: 0.6
    duration: [20, 40]
    steps:
      - {at: 0, obj: instrument_guitar, to: chair|sofa|armchair}
      - {at: end, obj: instrument_guitar, to: home}
  socializing:
    start: "19:30"
    sd: 40
    prob: 0.7
    weekend: {start: "16:00", sd: 60, prob: 0.9}
    duration: [40, 80]
    variants:
      - name: games
        weight: 2
        steps:
          - {at: 0, obj: chessboard, to: table|coffee_table}
          - {at: 0, obj: deck_of_cards, to: table|coffee_table}
          - {at: 5, obj: tea, to: table, prob: 0.5}
          - {at: 6, obj: cup|mug, to: table, prob: 0.6}
          - {at: end, obj: chessboard, to: home}
          - {at: end, obj: deck_of_cards, to: home}
          - {at: end, obj: tea, to: home, prob: 0.5}
          - {at: end, obj: cup|mug, to: sink|home, prob: 0.6}
      - name: donuts
        weight: 1
        steps:
          - {at: 0, obj: food_donut, to: table|coffee_table}
          - {at: 0, obj: plate, to: table|coffee_table}
          - {at: 2, obj: drinking_glass|cup, to: table|coffee_table}
          - {at: end, obj: food_donut, to: "@trashbag"}
          - {at: end, obj: plate, to: sink}
          - {at: end, obj: drinking_glass|cup, to: sink}
  evening_drink:
    start: "21:00"
    sd: 30
    prob: 0.4
    weekend: {prob: 0.7}
    duration: [20, 50]
    steps:
      - {at: 0, obj: wine_glass, to: coffee_table|table|side_table}
      - {at: 0, obj: wine, to: coffee_table|table|side_table}
      - {at: end, obj: wine, to: home}
      - {at: end, obj: wine_glass, to: sink}
  cleaning:
    start: "10:30"
    sd: 45
    prob: 0.35
    weekend: {prob: 0.8, start: "11:00", sd: 45}
    duration: [30, 60]
    steps:
      - {at: 0, obj: vacuum_cleaner, to: living_room}
      - {at: 10, obj: vacuum_cleaner, to: bedroom}
      - {at: 20, obj: vacuum_cleaner, to: kitchen|dining_room}
      - {at: 20, obj: cleaning_solution, to: kitchen_counter|table}
      - {at: 20, obj: washcloth, to: kitchen_counter|table}
      - {at: end, obj: cleaning_solution, to: home}
      - {at: end, obj: washcloth, to: sink|home}
      - {at: end, obj: vacuum_cleaner, to: home}
  laundry:
    start: "10:00"
    sd: 60
    prob: 0.2
    weekend: {prob: 0.6}
    duration: [30, 60]
    steps:
      - {at: 0, obj: laundry_basket, to: washing_machine|laundry_room}
      - {at: 0, obj: laundry_detergent, to: washing_machine}
      - {at: 5, obj: laundry_detergent, to: home}
      - {at: end, obj: laundry_basket, to: home}
      - {at: end, obj: clothes_shirt, to: home, prob: 0.5}
  take_out_trash:
    start: "20:00"
    sd: 60
    prob: 0.3
    duration: [3, 6]
    steps:
      - {at: 0, obj: trashbag, to: outside}
  watering_plants:
    start: "09:00"
    sd: 60
    prob: 0.3
    weekend: {prob: 0.6}
    duration: [5, 15]
    steps:
      - {at: 0, obj: watering_can, to: sink}
      - {at: 3, obj: watering_can, to: living_room|bedroom}
      - {at: end, obj: watering_can, to: home}
  feeding_pet:
    occurrences: [{start: "07:00", sd: 15, prob: 0.95}, {start: "18:00", sd: 30, prob: 0.9}]
    duration: [3, 6]
    steps:
      - {at: 0, obj: pet_food, to: kitchen_counter}
      - {at: 2, obj: pet_bowl, to: kitchen_counter, prob: 0.5}
      - {at: end, obj: pet_food, to: home}
      - {at: end, obj: pet_bowl, to: home, prob: 0.5}
  knitting:
    start: "17:00"
    sd: 45
    prob: 0.5
    duration: [30, 60]
    steps:
      - {at: 0, obj: knitting_yarn, to: sofa|armchair}
      - {at: end, obj: knitting_yarn, to: home}
  puzzles:
    start: "16:00"
    sd: 60
    prob: 0.4
    weekend: {prob: 0.7}
    duration: [30, 60]
    steps:
      - {at: 0, obj: jigsaw_puzzle, to: table|coffee_table}
      - {at: end, obj: jigsaw_puzzle, to: home, prob: 0.6}
  exercise:
    start: "06:30"
    sd: 20
    prob: 0.5
    weekend: {start: "10:00", sd: 40}
    duration: [20, 40]
    steps:
      - {at: 0, obj: yoga_mat, to: living_room|bedroom}
      - {at: 0, obj: dumbbells, to: living_room|bedroom, prob: 0.5}
      - {at: end, obj: yoga_mat, to: home}
      - {at: end, obj: dumbbells, to: home, prob: 0.5}
      - {at: end, obj: towel, to: "@laundry_basket|home", prob: 0.3}
  sleep:
    start: "22:45"
    sd: 25
    prob: 1.0
    duration: [60, 60]
    steps:
      - {at: 0, obj: glasses, to: nightstand|dresser, prob: 0.5}
      - {at: 0, obj: book, to: nightstand|bed, prob: 0.3}

person:
  always: [brushing_teeth, breakfast, lunch, dinner, watching_tv, sleep]
  choose:
    - {from: [computer_work, commute], n: 1, weights: [3, 1]}
    - {from: [packing_lunch, showering], n: 1}
    - {from: [showering, getting_dressed], n: [1, 2]}
  filler: [reading, listening_to_music, playing_music, socializing, snack, afternoon_coffee, taking_medication,
           cleaning, laundry, take_out_trash, watering_plants, feeding_pet, knitting, puzzles, exercise,
           evening_drink, shaving, afternoon_work]
  moves_per_day: [57, 65]
  first_move_share: [0.402, 0.408]   # aimed at by each person's reuse habit (HOMER+: 0.39-0.42)
  # household-level variation: a shift of the whole day, per-activity offsets, how loosely times are kept,
  # how strongly the person prefers one alternative (Dirichlet concentration; small = strong habits), and how
  # firmly optional activities become habits
  day_shift_sd: 30
  activity_shift_sd: 20
  time_sd_scale: [0.3, 0.8]
  preference_concentration: 0.3
  max_variants: 2          # a person plays at most this many variants of an activity part (their own habits)
  habit_strength: 0.8      # 0: every day drawn from the library's odds; 1: firm personal habits
  distractors: [4, 8]       # movable objects nobody moves in the routine (a home has more than it uses)
  max_movable: 50

one_off:
  rate: 3.0                # per day
  put_back: 0.5
  earliest: "07:00"
  latest: "22:00"
